"""Procedural surface textures for the underwater scenes.

Why: view synthesis (self-supervised depth, seed 000) matches pixels between frames, and a scene of
flat-coloured obstacles over a flat-coloured seafloor gives it nothing to match but silhouette edges
(on ``underwater_small`` the ground-truth warp beats a constant depth by 0.0002 photometric error).
Real seafloors and structures carry sand, rock and growth texture; these stand in for it.

A texture is grey multi-octave value noise, seamless when tiled, with mean ``MEAN``; PyBullet's
TinyRenderer multiplies it by the body's ``rgbaColor``, so obstacle colours keep their meaning. PNGs
are written once into a cache folder (PyBullet loads textures from files) and are the same on every
machine for the same name.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["MEAN", "noise_texture", "texture_path", "tiled_floor_mesh"]

MEAN = 0.8                        # the noise's centre: colours are divided by it before tinting
_VERSION = 1                      # in the cached file names: bump it whenever noise_texture's output changes
_OCTAVES = ((4, 1.0), (8, 0.7), (16, 0.5), (32, 0.35), (64, 0.25))   # (cells per side, amplitude)
_KIND_SEED = {"pillar": 11, "rock": 12, "box": 13, "wall": 14, "boundary": 15, "seafloor": 16}


def noise_texture(seed: int, size: int = 128, contrast: float = 0.22) -> np.ndarray:
    """(size, size) uint8 grey value noise, periodic over the image (tiles join without seams),
    centred on ``MEAN``·255 with standard deviation ``contrast``·255 before clipping to [0, 1] (which
    lowers the mean to ~0.78·255)."""
    import cv2

    rng = np.random.default_rng(int(seed))
    img = np.zeros((size, size), np.float32)
    for cells, amp in _OCTAVES:
        cells = min(cells, size)
        grid = np.tile(rng.standard_normal((cells, cells)).astype(np.float32), (3, 3))
        up = cv2.resize(grid, (3 * size, 3 * size), interpolation=cv2.INTER_CUBIC)
        img += amp * up[size:2 * size, size:2 * size]
    img = (img - img.mean()) / max(float(img.std()), 1e-6)
    return (np.clip(MEAN + contrast * img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def texture_path(kind: str, size: int = 128, cache_dir: str | os.PathLike | None = None) -> Path:
    """The PNG of ``kind``'s texture (written on first use; atomic, so processes may share the cache)."""
    import cv2

    if kind not in _KIND_SEED:
        raise ValueError(f"textures: unknown surface kind {kind!r} (known: {', '.join(_KIND_SEED)})")
    root = Path(cache_dir) if cache_dir else Path(tempfile.gettempdir()) / "uwrl_textures"
    path = root / f"{kind}_{size}_v{_VERSION}.png"
    if not path.exists():
        root.mkdir(parents=True, exist_ok=True)
        tmp = root / f".{path.name}.{os.getpid()}.png"
        grey = noise_texture(_KIND_SEED[kind], size)
        cv2.imwrite(str(tmp), np.repeat(grey[..., None], 3, -1))
        os.replace(tmp, path)
    return path


def tiled_floor_tiles(half_extent: tuple[float, float], tile: float) -> tuple[int, int]:
    """Quads along x and y of :func:`tiled_floor_mesh`: its grid starts at (-hx, -hy) and ends up to one
    tile past (hx, hy)."""
    return max(1, int(np.ceil(2 * half_extent[0] / tile))), max(1, int(np.ceil(2 * half_extent[1] / tile)))


def tiled_floor_mesh(half_extent: tuple[float, float], tile: float) -> tuple[list, list, list, list]:
    """A flat grid of ``tile``-metre quads covering ``[-hx, hx] × [-hy, hy]`` in the body's x-y plane,
    each quad with UVs 0..1 (the texture repeats per tile): (vertices, indices, uvs, normals) for
    ``createVisualShape(GEOM_MESH, ...)``, normals along +z."""
    nx, ny = tiled_floor_tiles(half_extent, tile)
    verts, idx, uvs = [], [], []
    for i in range(nx):
        for j in range(ny):
            x0, y0 = -half_extent[0] + i * tile, -half_extent[1] + j * tile
            k = len(verts)
            verts += [[x0, y0, 0.0], [x0 + tile, y0, 0.0], [x0 + tile, y0 + tile, 0.0], [x0, y0 + tile, 0.0]]
            uvs += [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
            idx += [k, k + 1, k + 2, k, k + 2, k + 3]
    return verts, idx, uvs, [[0.0, 0.0, 1.0]] * len(verts)
