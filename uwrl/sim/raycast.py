"""Batched analytic depth, range and object-id renderer for the obstacle scenes (``sim.renderer=raycast``).

Why: PyBullet's TinyRenderer rasterises every triangle of every body for each frame (~87 frames/s
at 416x128 on one core); the scenes of :mod:`uwrl.sim.scenes` are vertical extrusions (pillars =
circles, boxes and walls = oriented rectangles, the seafloor = a box top) plus rocks (columns of
spheres), whose ray intersections are closed-form. One call renders B cameras (one scene each).

Same outputs and conventions as :meth:`uwrl.sim.camera.Camera.render` (pose via ``Camera.pose``,
the camera's K and its ray grid): ``depth`` = planar depth along the optical axis, ``range`` =
``depth * ray_norm``, ``segmentation`` = PyBullet body ids as :func:`uwrl.sim.scenes.build_in_pybullet`
creates them (-1 = nothing); pixels beyond ``far`` or without a hit (``hit`` False) carry depth = ``far``
and range = inf, as the camera's.
Surfaces: PyBullet draws pillars and spheres as polyhedra inside the true shape; they are stood in
for by a cylinder/sphere of ``CYLINDER_RADIUS_SCALE``/``SPHERE_RADIUS_SCALE`` times the radius (the
middle of the measured range, so the depths differ by at most ~1.4 % / 3.2 % of a radius head-on).

Work per frame, column by column (a column's rays share x_u; world direction ``d = P_u + y_v Q``
with ``P_u = x_u R0 + R2``, ``Q = R1`` the optical axes in NED, so a ray's parameter is its depth;
pixel arrays are (rows, columns or pairs) so that per-pair factors broadcast along the long axis):
    1. per (obstacle, column): does its bounding circle meet the column's fan of horizontal
       directions within reach (far)? and, for the prisms that span every other obstacle's height
       with the camera inside that height, do both fan edges enter it, so that it hides everything
       farther than its farthest entry (``occluder``)? Only obstacles in front of the column's
       nearest occluder are kept: ~1.3 per column in the obstacle fields.
    2. per kept (prism, column) pair: each pixel's exact entry into the prism (2-D circle or
       rectangle slab x depth slab), then the minimum per column. Depth and body id travel packed in
       one int32 (see ``render``), so that minimum also picks the id;
    3. rock spheres only on the rows each sphere can touch in a kept column (ragged pixel list);
    4. the seafloor as a plane when it covers the whole reachable disc, else as a box.
Backends (``backend``, ``sim.raycast_backend``): ``numba`` (:mod:`uwrl.sim.raycast_kernel`: these steps
compiled, column by column, the same images bit for bit), ``numpy`` (the reference, below), ``torch``
(:mod:`uwrl.sim.raycast_torch`: dense culling and per-pixel tracing on ``device``, a GPU's layout; the
same surfaces to float32 rounding) and ``auto`` (numba when it imports, else numpy, on every device: the
envs render one camera per call, where torch's ~900 small operations per frame cost ~12 ms on a CPU
thread against numba's ~0.4 ms, and a GPU launches them no faster; torch pays for batched calls, so it
is asked for by name). Rates against getCameraImage: ``make bench ARGS=--raycast-only``.
A camera inside an obstacle, a rock sphere or the seafloor box (below the floor) sees that solid
everywhere: depth = near, hit True, segmentation = its body id (a defined output, tested).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .camera import Camera
from .scenes import Scene

__all__ = ["RaycastGeometry", "RaycastRenderer", "pybullet_body_ids", "RENDERERS", "BACKENDS", "resolve_backend",
           "resolve_torch_device"]

RENDERERS = ("pybullet", "raycast")
BACKENDS = ("auto", "numba", "numpy", "torch")
_BIG = np.float32(1e30)                                       # "no hit" depth (finite: it carries an id)
_NONE_BITS = np.array(_BIG).view(np.int32)
_CIRCLE, _RECT = 0, 1
_MAX_COMPOUND = 16     # spheres per rock body, as build_in_pybullet chunks them
# PyBullet draws a sphere as a hull whose surface lies at 0.934..0.998 of the radius (measured here on
# radii 0.3, 0.6, 1 m at 4 m: median 0.954); this radius keeps the depth within +-3.2 % r of its hull
SPHERE_RADIUS_SCALE = 0.966
# and a cylinder as a prism whose faces lie at 0.973..1.0 of the radius (measured on radii 0.2 and 0.6 m)
CYLINDER_RADIUS_SCALE = 0.987


def pybullet_body_ids(scene: Scene) -> dict[int, list[int]]:
    """Obstacle index -> its PyBullet body ids in creation order, as ``build_in_pybullet`` assigns them in
    a fresh client (rock chunks of 16 spheres in order; the seafloor's textured mesh last)."""
    out: dict[int, list[int]] = {}
    nxt = 0
    for i, o in enumerate(scene.obstacles):
        n = -(-len(o.parts) // _MAX_COMPOUND) if o.kind == "rock" else 1
        out[i] = list(range(nxt, nxt + n))
        nxt += n
    if scene.config.texture:
        for i, o in enumerate(scene.obstacles):
            if o.kind == "seafloor":
                out[i].append(nxt)
                nxt += 1
    return out


def resolve_backend(backend: str, device: str = "cpu") -> str:
    """``auto`` -> ``numba`` when it imports, else ``numpy`` (see the module docstring: not torch, whatever
    ``device`` is); ``torch`` renders on ``device`` (auto | cpu | cuda | cuda:N, the run's). An unknown name,
    a missing numba or a cuda device without a GPU is a one-line error."""
    if backend not in BACKENDS:
        raise ValueError(f"raycast: backend must be one of {', '.join(BACKENDS)} (got {backend!r}) "
                         f"(fix: sim.raycast_backend=auto)")
    if backend == "torch":
        resolve_torch_device(device)
        return "torch"
    if backend == "numpy":
        return backend
    try:
        import numba  # noqa: F401
    except ImportError:
        if backend == "numba":
            raise ValueError("raycast: backend numba needs the numba package (fix: pip install numba, "
                             "or sim.raycast_backend=numpy)") from None
        return "numpy"
    return "numba"


def check_renderer_settings(sim: str, renderer: str, backend: str, device: str) -> None:
    """A sim config's ``renderer``, ``raycast_backend`` and ``raycast_device`` (one-line errors naming
    ``sim``); the device is checked only where raycast renders off the CPU."""
    if renderer not in RENDERERS:
        raise ValueError(f"{sim}: renderer must be one of {', '.join(RENDERERS)} (got {renderer!r}) "
                         f"(fix: sim.renderer=pybullet)")
    if backend not in BACKENDS:
        raise ValueError(f"{sim}: raycast_backend must be one of {', '.join(BACKENDS)} "
                         f"(got {backend!r}) (fix: sim.raycast_backend=auto)")
    if renderer == "raycast" and device != "cpu":
        from uwrl.device import is_device_name

        if not is_device_name(device):
            raise ValueError(f"{sim}: raycast_device must be auto, cpu, cuda or cuda:N (got {device!r}) "
                             f"(fix: sim.raycast_device=cpu)")


def resolve_torch_device(device: str):
    """The torch device of ``device`` (:func:`uwrl.device.resolve_device`; its one-line errors, prefixed)."""
    from uwrl.device import resolve_device

    try:
        return resolve_device(device)
    except ValueError as e:
        raise ValueError(f"raycast: {e}") from None


def _invert(body_to_obstacle: Mapping[int, int]) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for body, idx in sorted(body_to_obstacle.items()):
        out.setdefault(int(idx), []).append(int(body))
    return out


@dataclass
class RaycastGeometry:
    """One scene as closed-form primitives (NED metres). Prisms: footprint centre ``q`` (n, 2), kind
    (circle/rect), half extents ``half`` (n, 2) (circle: radius twice), own x axis ``axis`` (n, 2),
    depth slab ``zt`` <= ``zb``, bounding radius, body id, ``floor_like`` (never hidden by others).
    Rocks: centre, bounding radius, slab, and their spheres' rows ``[s0, s1)`` of ``spheres``
    (m, 4: north, east, down, r) with one body id each. ``plane``: (z, half_n, half_e, body) of the
    rectangles that may stand in for the seafloor box's top (the textured mesh first), with the prisms each
    replaces (the box's top hides nothing under the mesh: the mesh stays a prism unless it is the plane)."""

    q: np.ndarray
    kind: np.ndarray
    half: np.ndarray
    axis: np.ndarray
    zt: np.ndarray
    zb: np.ndarray
    bound: np.ndarray
    body: np.ndarray
    floor_like: np.ndarray
    rock_q: np.ndarray
    rock_bound: np.ndarray
    rock_zt: np.ndarray
    rock_zb: np.ndarray
    rock_s: np.ndarray
    spheres: np.ndarray
    sphere_body: np.ndarray
    plane: list
    floor_box: int      # prism index of the seafloor box, -1 if none
    _flat: tuple | None = field(default=None, init=False, repr=False, compare=False)   # the kernel's arrays

    def kernel_arrays(self) -> tuple:
        """This scene as the compiled kernel's arrays (built once): prisms, rocks, spheres, planes
        (z, half_n, half_e, body) and the prisms each plane replaces (-1 = none); then the largest body id."""
        if self._flat is None:
            c = np.ascontiguousarray
            planes = np.array([pl[:4] for pl in self.plane], np.float64).reshape(-1, 4)
            pl_prism = np.array([tuple(pl[4]) + (-1,) * (2 - len(pl[4])) for pl in self.plane], np.int64).reshape(-1, 2)
            self._flat = (c(self.q), c(self.kind), c(self.half), c(self.axis), c(self.zt), c(self.zb), c(self.bound),
                          c(self.body), c(self.floor_like), c(self.rock_q), c(self.rock_bound), c(self.rock_zt),
                          c(self.rock_zb), c(self.rock_s), c(self.spheres), c(self.sphere_body), planes, pl_prism,
                          max(int(self.body.max(initial=0)), int(self.sphere_body.max(initial=0))))
        return self._flat

    @classmethod
    def from_scene(cls, scene: Scene, body_to_obstacle: Mapping[int, int] | None = None) -> "RaycastGeometry":
        """``body_to_obstacle``: the sim's {body id: obstacle index} (default: the ids a fresh client gives)."""
        ids = pybullet_body_ids(scene) if body_to_obstacle is None else _invert(body_to_obstacle)
        P = _prism_lists()
        R = {k: [] for k in ("q", "bound", "zt", "zb", "s")}
        spheres, sphere_body, plane, floor_box = [], [], [], -1

        def prism(q, kind, half, yaw, zt, zb, body, floor_like=False):
            _add_prism(P, q, kind, half, yaw, zt, zb, body, floor_like)

        for i, o in enumerate(scene.obstacles):
            bodies = ids.get(i, [])
            if not bodies:
                continue
            n, e, _ = o.position
            if o.kind == "pillar":
                r = 0.5 * o.size[0] * CYLINDER_RADIUS_SCALE
                prism((n, e), _CIRCLE, (r, r), 0.0, o.top, o.bottom, bodies[0])
            elif o.kind == "rock":
                c, s = math.cos(o.yaw), math.sin(o.yaw)
                s0 = len(spheres)
                for k, (dx, dy, dz, r) in enumerate(o.parts):
                    spheres.append((n + c * dx - s * dy, e + s * dx + c * dy, o.position[2] + dz, r * SPHERE_RADIUS_SCALE))
                    sphere_body.append(bodies[min(k // _MAX_COMPOUND, len(bodies) - 1)])
                R["q"].append((n, e))
                R["bound"].append(0.5 * max(o.size[0], o.size[1]))
                R["zt"].append(o.top)
                R["zb"].append(o.bottom)
                R["s"].append((s0, len(spheres)))
            else:
                floor = o.kind == "seafloor"
                if floor:
                    floor_box = len(P["q"])
                prism((n, e), _RECT, (0.5 * o.size[0], 0.5 * o.size[1]), o.yaw, o.top, o.bottom, bodies[0], floor)
                if floor:
                    if len(bodies) > 1:   # the textured mesh, 1 mm above the box (scenes._textured_floor)
                        cfg = scene.config
                        hn, he = 0.5 * cfg.length + cfg.texture_margin, 0.5 * cfg.width + cfg.texture_margin
                        z = o.top - 1e-3
                        prism((0.0, 0.0), _RECT, (hn, he), 0.0, z, z, bodies[1], True)
                        plane.append((z, hn, he, bodies[1], (floor_box, floor_box + 1)))
                    if abs(math.sin(o.yaw)) < 1e-12 and abs(n) < 1e-12 and abs(e) < 1e-12:
                        plane.append((o.top, 0.5 * o.size[0], 0.5 * o.size[1], bodies[0], (floor_box,)))
        return cls._assemble(P, R, spheres, sphere_body, plane, floor_box)

    @classmethod
    def from_quad_scene(cls, scene, body_to_obstacle: Mapping[int, int] | None = None) -> "RaycastGeometry":
        """A :class:`~uwrl.sim.quad_scenes.QuadScene` (forest, indoor corridor) as prisms, one per PyBullet body
        that :func:`~uwrl.sim.quad_scenes.build_quad_scene` makes; ``body_to_obstacle`` its {body id: obstacle
        index} (default: the ids a fresh client gives).

        Trunks and pillars: circles of ``CYLINDER_RADIUS_SCALE`` r (PyBullet's cylinders as the seafloor
        pillars; measured on 12 m trunks of r 0.15-0.4 m and 3 m pillars of r 0.1-0.25 m, head-on over 96
        rotations: faces at 0.929..1.003 r, median 0.986). Walls and boxes: rectangles over their depth slab, one per texture piece. Ground and
        floor: their box and tiled mesh (1 mm above), floor-like (never hidden, below the top counts as
        inside). The ceiling: its pieces' bottom faces (zero-thickness rectangles at the corridor's top):
        from inside the corridor nothing else of it shows (its sides lie outside the walls), and a box
        reaching above the walls' top would keep every wall from being an occluder (``_trace``: an occluder
        spans every other obstacle's height). No plane: the ground is not centred on the origin and the
        corridor's floor is narrower than the camera's reach."""
        from .quad_scenes import quad_body_ids, visual_pieces
        from .textures import tiled_floor_tiles

        ids = quad_body_ids(scene) if body_to_obstacle is None else _invert(body_to_obstacle)
        cfg = scene.config
        P = _prism_lists()
        for i, o in enumerate(scene.obstacles):
            bodies = ids.get(i, [])
            if not bodies:
                continue
            if o.kind in ("trunk", "pillar"):
                r = 0.5 * o.size[0] * CYLINDER_RADIUS_SCALE
                n, e, z = o.position
                _add_prism(P, (n, e), _CIRCLE, (r, r), 0.0, z - 0.5 * o.size[2], z + 0.5 * o.size[2], bodies[0])
                continue
            floor = o.kind in ("ground", "floor")
            pieces = visual_pieces(o, cfg)
            for (c, size), body in zip(pieces, bodies):
                zt, zb = c[2] - 0.5 * size[2], c[2] + 0.5 * size[2]
                if o.kind == "ceiling":
                    zt = zb
                _add_prism(P, (c[0], c[1]), _RECT, (0.5 * size[0], 0.5 * size[1]), o.yaw, zt, zb, body, floor)
            if floor and len(bodies) > len(pieces):     # the tiled mesh 1 mm above the box (build_quad_scene)
                # its grid starts at (-hx, -hy) of an unrotated body: PyBullet's x north, y west
                h = (0.5 * o.size[0], 0.5 * o.size[1])
                half = tuple(0.5 * cfg.texture_tile * n for n in tiled_floor_tiles(h, cfg.texture_tile))
                q = (o.position[0] + half[0] - h[0], o.position[1] - (half[1] - h[1]))
                z = o.position[2] - 0.5 * o.size[2] - 1e-3
                _add_prism(P, q, _RECT, half, 0.0, z, z, bodies[len(pieces)], True)
        return cls._assemble(P, {k: [] for k in ("q", "bound", "zt", "zb", "s")}, [], [], [], -1)

    @classmethod
    def _assemble(cls, P: dict, R: dict, spheres, sphere_body, plane, floor_box) -> "RaycastGeometry":
        f = lambda v, dt=np.float64: np.asarray(v, dt)  # noqa: E731
        return cls(f(P["q"]).reshape(-1, 2), f(P["kind"], np.int8), f(P["half"]).reshape(-1, 2),
                   f(P["axis"]).reshape(-1, 2), f(P["zt"]), f(P["zb"]), f(P["bound"]), f(P["body"], np.int32),
                   f(P["floor_like"], bool), f(R["q"]).reshape(-1, 2), f(R["bound"]), f(R["zt"]), f(R["zb"]),
                   f(R["s"], np.int64).reshape(-1, 2), f(spheres).reshape(-1, 4), f(sphere_body, np.int32),
                   plane, floor_box)


def _prism_lists() -> dict[str, list]:
    return {k: [] for k in ("q", "kind", "half", "axis", "zt", "zb", "bound", "body", "floor_like")}


def _add_prism(P: dict, q, kind, half, yaw, zt, zb, body, floor_like=False) -> None:
    """One prism row: footprint centre q (north, east), circle/rect, half extents, own x axis at ``yaw``,
    depth slab zt <= zb (NED), body id; ``floor_like``: never hidden, below its top counts as inside."""
    P["q"].append(q)
    P["kind"].append(kind)
    P["half"].append(half)
    P["axis"].append((math.cos(yaw), math.sin(yaw)))
    P["zt"].append(zt)
    P["zb"].append(zb)
    P["bound"].append(half[0] if kind == _CIRCLE else math.hypot(*half))
    P["body"].append(body)
    P["floor_like"].append(floor_like)


def _scatter_min(best, j, vals):
    """best[:, j[i]] = min(best[:, j[i]], vals[:, i]) for sorted column indices j, layer by layer of equal j
    (NumPy's minimum.reduceat over pairs is ~50x slower than these gathers)."""
    first = np.r_[True, j[1:] != j[:-1]]
    rank = np.arange(len(j)) - np.flatnonzero(first)[np.cumsum(first) - 1]
    for r in range(int(rank.max(initial=-1)) + 1):
        sel = np.flatnonzero(rank == r) if r else np.flatnonzero(first)
        jj = best[:, j[sel]]
        best[:, j[sel]] = np.minimum(jj, vals[:, sel], out=jj)


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class RaycastRenderer:
    """Renders :class:`RaycastGeometry` scenes from a :class:`~uwrl.sim.camera.Camera`'s intrinsics.

    ``render(geoms, positions, quats)``: B scenes (one geometry, or a list of B), vehicle poses
    (B, 3) NED and (B, 4) FRD->NED xyzw -> dict of (B, H, W) ``depth``, ``range`` float32,
    ``segmentation`` int32, ``hit`` bool. ``render_one`` takes and returns one frame. ``backend``, ``device``:
    see :func:`resolve_backend`; ``chunk`` (NumPy): cameras traced together."""

    def __init__(self, camera: Camera, chunk: int = 4, backend: str = "auto", device: str = "cpu"):
        self.camera = cam = camera
        self.backend = resolve_backend(backend, device)
        if self.backend == "torch":
            from .raycast_torch import TorchRaycaster

            self._torch = TorchRaycaster(cam, resolve_torch_device(device))
        self.chunk = int(chunk)   # cameras traced together: their work arrays stay in the CPU caches
        self._batch: tuple = ((), None)    # the last batch's scenes and their concatenated kernel arrays
        self.H, self.W = cam.height, cam.width
        self.x = cam.rays[0, :, 0].astype(np.float64)           # (W,) x_u
        self.y = cam.rays[:, 0, 1].astype(np.float64)           # (H,) y_v
        self.y32 = self.y.astype(np.float32)[:, None]           # (H, 1): pixel arrays are (H, columns)
        self.yy32 = (self.y * self.y).astype(np.float32)[:, None]
        self._y32, self._yy32 = self.y32[:, 0].copy(), self.yy32[:, 0].copy()   # the kernel's (H,) rows
        self.near, self.far = float(cam.near), float(cam.far)
        self.ray_norm = cam.ray_norm

    # ------------------------------------------------------------------ public
    def render_one(self, geom: RaycastGeometry, position, quat) -> dict[str, np.ndarray]:
        out = self.render([geom], np.asarray(position, np.float64)[None], np.asarray(quat, np.float64)[None])
        return {k: v[0] for k, v in out.items()}

    def render(self, geoms, positions, quats, out: dict | None = None) -> dict[str, np.ndarray]:
        """``out``: a previous result of the same batch size to write into (a batch of 64 frames is 44 MB,
        whose fresh pages cost ~140 us a frame to fault in); returned."""
        positions = np.asarray(positions, np.float64).reshape(-1, 3)
        quats = np.asarray(quats, np.float64).reshape(-1, 4)
        B = positions.shape[0]
        geoms = [geoms] * B if isinstance(geoms, RaycastGeometry) else list(geoms)
        if len(geoms) != B or quats.shape[0] != B:
            raise ValueError(f"raycast: {len(geoms)} scenes, {B} positions and {quats.shape[0]} quaternions "
                             f"(fix: one scene and one pose per camera)")
        poses = [self.camera.pose(positions[b], quats[b]) for b in range(B)]
        C = np.stack([p for p, _ in poses])                      # (B, 3) optical centres NED
        Rm = np.stack([r for _, r in poses])                     # (B, 3, 3) optical -> NED
        if out is not None:
            kinds = {k: (v.shape, v.dtype, v.flags.c_contiguous) for k, v in out.items()} if isinstance(out, dict) else None
            if kinds != {k: ((B, self.H, self.W), np.dtype(t), True) for k, t in
                         (("depth", np.float32), ("range", np.float32), ("segmentation", np.int32), ("hit", bool))}:
                raise ValueError(f"raycast: out must be a render result for {B} cameras of {self.H}x{self.W} "
                                 f"(fix: pass the previous render's dict, or out=None)")
        if self.backend == "numba":
            return self._render_kernel(geoms, C, Rm, out)
        if self.backend == "torch":
            return self._torch.render(geoms, C, Rm, out)
        H, W, n = self.H, self.W, self.chunk
        packed = np.empty((B, H, W), np.int32)
        # depth and body in one int32: a positive float32's bits order like its value, so the low bits
        # can carry body id + 1 (0 = nothing) and one integer minimum finds the nearest surface and its
        # body together; costs < 2^(nbits - 23) of the depth (< 1 mm at 30 m for ids below 255)
        top = max([int(g.body.max(initial=0)) for g in geoms] + [int(g.sphere_body.max(initial=0)) for g in geoms])
        nbits = max(8, int(top + 1).bit_length())
        codes = np.int32((1 << nbits) - 1)
        for b0 in range(0, B, n):                                   # a few cameras at a time: cache-sized arrays
            bits = self._trace(geoms[b0:b0 + n], C[b0:b0 + n], Rm[b0:b0 + n], nbits)   # (H, n*W)
            packed[b0:b0 + n] = bits.reshape(H, -1, W).transpose(1, 0, 2)
        seg = packed & codes
        depth = (packed & ~codes).view(np.float32)
        hit = depth <= np.float32(self.far)
        seg *= hit
        seg -= 1
        np.clip(depth, np.float32(self.near), np.float32(self.far), out=depth)
        rng = depth * self.ray_norm
        np.copyto(rng, np.float32(np.inf), where=~hit)
        res = {"depth": depth, "range": rng, "segmentation": seg, "hit": hit}
        if out is None:
            return res
        for k, v in res.items():
            np.copyto(out[k], v)
        return out

    def _render_kernel(self, geoms: Sequence[RaycastGeometry], C: np.ndarray, Rm: np.ndarray,
                       out: dict | None) -> dict[str, np.ndarray]:
        from .raycast_kernel import render_batch

        last, arrays = self._batch
        if len(last) != len(geoms) or any(a is not b for a, b in zip(last, geoms)):
            arrays = self._concat([g.kernel_arrays() for g in geoms])
            self._batch = (tuple(geoms), arrays)
        *scene, top = arrays
        nbits = max(8, int(top + 1).bit_length())       # as render's packing
        B, H, W, cam = len(geoms), self.H, self.W, self.camera
        if out is None:
            out = {"depth": np.empty((B, H, W), np.float32), "range": np.empty((B, H, W), np.float32),
                   "segmentation": np.empty((B, H, W), np.int32), "hit": np.empty((B, H, W), bool)}
        render_batch(C, Rm, self.x, self.y, self._y32, self._yy32, self.ray_norm,
                     self.near, self.far, float(cam.fy), float(cam.cy), *scene, nbits,
                     out["depth"], out["range"], out["segmentation"], out["hit"])
        return out

    @staticmethod
    def _concat(flats: list[tuple]) -> tuple:
        """Per-scene kernel arrays -> one set for the batch with offsets (B + 1,) per kind of row; sphere and
        prism indices shifted to the batch's rows."""
        def off(i):
            return np.cumsum([0] + [len(f[i]) for f in flats]).astype(np.int64)
        p_off, r_off, s_off, pl_off = off(0), off(9), off(14), off(16)
        cat = lambda i: np.ascontiguousarray(np.concatenate([f[i] for f in flats]))  # noqa: E731
        rs = np.concatenate([f[13] + s_off[b] for b, f in enumerate(flats)]).reshape(-1, 2)
        pl_prism = np.concatenate([np.where(f[17] >= 0, f[17] + p_off[b], -1) for b, f in enumerate(flats)]).reshape(-1, 2)
        return (p_off, *(cat(i) for i in range(9)), r_off, *(cat(i) for i in range(9, 13)), rs, s_off, cat(14),
                cat(15), pl_off, cat(16), pl_prism, max(f[18] for f in flats))

    # ----------------------------------------------------------------- tracing
    def _trace(self, geoms: Sequence[RaycastGeometry], C: np.ndarray, Rm: np.ndarray, nbits: int):
        B, H, W, far, near = len(geoms), self.H, self.W, self.far, self.near
        x, y = self.x, self.y
        R0, Q, R2 = Rm[:, :, 0], Rm[:, :, 1], Rm[:, :, 2]
        Pc = x[None, :, None] * R0[:, None, :] + R2[:, None, :]          # (B, W, 3) per column
        Pf = Pc.reshape(B * W, 3)
        env_col = np.repeat(np.arange(B), W)
        # column fans: horizontal directions of the top and bottom rows, reach
        Et = Pc[..., :2] + y[0] * Q[:, None, :2]
        Eb = Pc[..., :2] + y[-1] * Q[:, None, :2]
        Qh2 = np.einsum("bi,bi->b", Q[:, :2], Q[:, :2])[:, None]
        ys = np.clip(-np.einsum("bwi,bi->bw", Pc[..., :2], Q[:, :2]) / np.maximum(Qh2, 1e-300), y[0], y[-1])
        closest = np.linalg.norm(Pc[..., :2] + ys[..., None] * Q[:, None, :2], axis=-1)
        degenerate = closest < 1e-6                                        # a vertical ray: every azimuth
        nt, nb = np.linalg.norm(Et, axis=-1), np.linalg.norm(Eb, axis=-1)
        reach = far * np.maximum(nt, nb)                                  # (B, W) horizontal metres
        at, ab = np.arctan2(Et[..., 1], Et[..., 0]), np.arctan2(Eb[..., 1], Eb[..., 0])
        span = _wrap(ab - at)
        mid, hw = at + 0.5 * span, 0.5 * np.abs(span)

        # per-column pixel coefficients: |d_h|^2, |d|^2 = A0 + y A1 + y^2 A2 and d_z = Pz + y Qz
        Qe = Q[env_col]
        Ah = np.stack([Pf[:, 0] ** 2 + Pf[:, 1] ** 2, 2 * (Pf[:, 0] * Qe[:, 0] + Pf[:, 1] * Qe[:, 1]),
                       Qe[:, 0] ** 2 + Qe[:, 1] ** 2], 1)
        A3 = np.stack([np.einsum("ji,ji->j", Pf, Pf), 2 * np.einsum("ji,ji->j", Pf, Qe), np.einsum("ji,ji->j", Qe, Qe)], 1)

        # the seafloor as a plane where it covers every reachable point, else as its box
        keep_mask = np.int32(~((1 << nbits) - 1))
        best = np.full((H, B * W), _NONE_BITS & keep_mask, np.int32)     # image rows x the chunk's columns

        def pack(t, code):
            """float32 depths (H, n) -> packed int32 (in place) with code (n,) or a scalar."""
            bits = t.view(np.int32)
            bits &= keep_mask
            bits |= code
            return bits
        plane_env, plane_z, plane_body = np.zeros(B, bool), np.zeros(B), np.full(B, -1, np.int32)
        replaced = []
        for b, g in enumerate(geoms):
            R = float(reach[b].max())
            for z, hn, he, body, prisms in g.plane:
                if C[b, 2] < z and abs(C[b, 0]) + R < hn and abs(C[b, 1]) + R < he:
                    plane_env[b], plane_z[b], plane_body[b] = True, z, body
                    replaced.append((b, prisms))
                    break
        dzc = self.y32 * Qe[:, 2].astype(np.float32)
        dzc += Pf[:, 2].astype(np.float32)
        with np.errstate(divide="ignore"):
            inv_up = np.reciprocal(np.minimum(dzc, np.float32(-1e-30)))      # 1/d_z where rising, ~-1e30 else
        if plane_env.any():
            cols = np.flatnonzero(plane_env[env_col])
            e = env_col[cols]
            dz = np.maximum(dzc[:, cols], np.float32(1e-30))
            tf = np.divide((plane_z[e] - C[e, 2]).astype(np.float32), dz, out=dz)
            np.minimum(tf, _BIG, out=tf)
            best[:, cols] = pack(tf, (plane_body[e] + 1).astype(np.int32))

        # all prisms of the batch, one row each
        pe = np.concatenate([np.full(len(g.q), b) for b, g in enumerate(geoms)]).astype(np.int64)
        cat = lambda k: np.concatenate([getattr(g, k) for g in geoms])  # noqa: E731
        gq, gkind, ghalf, gaxis = cat("q"), cat("kind"), cat("half"), cat("axis")
        gzt, gzb, gbound, gbody, gfloor = cat("zt"), cat("zb"), cat("bound"), cat("body"), cat("floor_like")
        # in plane envs the box and mesh are the plane
        gskip = np.zeros(len(pe), bool)
        first = np.cumsum([0] + [len(g.q) for g in geoms])
        for b, prisms in replaced:
            gskip[first[b] + np.array(prisms)] = True
        rock_env = np.concatenate([np.full(len(g.rock_q), b) for b, g in enumerate(geoms)]).astype(np.int64)
        rq, rbound, rzt, rzb = cat("rock_q").reshape(-1, 2), cat("rock_bound"), cat("rock_zt"), cat("rock_zb")
        s_off = np.cumsum([0] + [len(g.spheres) for g in geoms])[:-1]
        rs = (np.concatenate([g.rock_s + o for g, o in zip(geoms, s_off)]) if len(rock_env)
              else np.zeros((0, 2), np.int64))
        spheres, sphere_body = cat("spheres").reshape(-1, 4), cat("sphere_body")

        # heights for occlusion: nothing below the floor plane is visible; floor-like prisms are never hidden
        zb_eff = np.where(plane_env[pe], np.minimum(gzb, plane_z[pe]), gzb)
        ztop = np.full(B, np.inf)
        zbot = np.full(B, -np.inf)
        obst = ~gfloor & ~gskip
        np.minimum.at(ztop, pe[obst], gzt[obst])
        np.maximum.at(zbot, pe[obst], zb_eff[obst])
        if len(rock_env):
            np.minimum.at(ztop, rock_env, rzt)
            np.maximum.at(zbot, rock_env, np.where(plane_env[rock_env], np.minimum(rzb, plane_z[rock_env]), rzb))

        # column fans in angle: sorted per camera unless a column holds a vertical ray or the image wraps
        center = mid[:, W // 2:W // 2 + 1]
        rel_mid = _wrap(mid - center)
        fallback = degenerate.any(1) | ~(np.diff(rel_mid, axis=1) > 0).all(1) | (np.abs(rel_mid) > 3.0).any(1)
        key = (rel_mid + 10.0 * np.arange(B)[:, None]).reshape(-1)
        hw_max, reach_max = hw.max(1), reach.max(1)
        reach_f, mid_f, hw_f = reach.reshape(-1), mid.reshape(-1), hw.reshape(-1)

        def pairs(qc, bound, env):
            """(primitive, column j) pairs whose bounding circle meets the column's fan within reach."""
            m = qc - C[env, :2]
            dist = np.hypot(m[:, 0], m[:, 1])
            ang = np.arctan2(m[:, 1], m[:, 0])
            inside = dist <= bound
            delta = np.where(inside, np.pi, np.arcsin(np.minimum(bound / np.maximum(dist, 1e-12), 1.0)))
            near_k = dist - bound
            rel = _wrap(ang - center[env, 0])
            lo, hi = rel - delta - hw_max[env] - 1e-9, rel + delta + hw_max[env] + 1e-9
            full = inside | fallback[env] | (lo < -np.pi) | (hi > np.pi)
            off = 10.0 * env
            u0 = np.where(full, 0, np.searchsorted(key, lo + off) - env * W)
            u1 = np.where(full, W, np.searchsorted(key, hi + off, side="right") - env * W)
            L = np.where(near_k <= reach_max[env], np.clip(u1, 0, W) - np.clip(u0, 0, W), 0)
            idx = np.repeat(np.arange(len(env)), L)
            u = np.repeat(np.clip(u0, 0, W), L) + (np.arange(int(L.sum())) - np.repeat(np.cumsum(L) - L, L))
            j = env[idx] * W + u
            ok = (near_k[idx] <= reach_f[j]) & ((np.abs(_wrap(ang[idx] - mid_f[j])) <= hw_f[j] + delta[idx] + 1e-9)
                                                | degenerate.reshape(-1)[j])
            return idx[ok], j[ok], near_k

        live = np.flatnonzero(~gskip)
        pk, pj, _ = pairs(gq[live], gbound[live], pe[live])
        pk = live[pk]
        near_all = np.full(len(pe), np.inf)
        m_ = gq - C[pe, :2]
        near_all[:] = np.hypot(m_[:, 0], m_[:, 1]) - gbound
        # occluders: both fan edges enter the footprint; they hide what lies beyond their farthest entry
        elig = (~gfloor & ~gskip & (gzt <= ztop[pe] + 1e-9) & (zb_eff >= zbot[pe] - 1e-9)
                & (C[pe, 2] >= gzt) & (C[pe, 2] <= gzb))
        Docc = np.full(B * W, np.inf)
        oc = elig[pk] & ~degenerate.reshape(-1)[pj]
        if oc.any():
            k, j = pk[oc], pj[oc]
            h = np.maximum(*(self._entry_2d(E.reshape(-1, 2)[j], C[pe[k], :2], gq[k], gkind[k], ghalf[k], gaxis[k])
                             for E in (Et, Eb)))
            np.minimum.at(Docc, j, h)
        keep = (near_all[pk] < Docc[pj]) | gfloor[pk]
        ks, jcol = pk[keep], pj[keep]
        fast_g = plane_env[pe] & (C[pe, 2] >= gzt) & (C[pe, 2] <= gzb) & (gzb >= plane_z[pe])
        for kind, fast in ((_CIRCLE, True), (_CIRCLE, False), (_RECT, True), (_RECT, False)):
            sel = (gkind[ks] == kind) & (fast_g[ks] == fast)
            if sel.any():
                k, j = ks[sel], jcol[sel]
                order = np.argsort(j, kind="stable")
                k, j = k[order], j[order]
                tp = self._prisms(kind, fast, k, j, C, Pf, Qe, Ah, gq, ghalf, gaxis, gzt, gzb, env_col, inv_up)
                _scatter_min(best, j, pack(tp, (gbody[k] + 1).astype(np.int32)))

        # rocks: spheres on the rows they can touch, in the columns where the rock is not hidden
        sph = None
        if len(rock_env):
            rk, rj, rnear = pairs(rq, rbound, rock_env)
            sel = rnear[rk] < Docc[rj]
            rk, rj = rk[sel], rj[sel]
            if rk.size:
                sph = self._spheres(rs[rk], rj, spheres, sphere_body, C, Pf, Qe, A3, env_col, Docc)
                if sph is not None:
                    pix, ts, sb = sph
                    np.minimum.at(best.reshape(-1), pix, pack(ts, (sb + 1).astype(np.int32)))

        # a camera inside a solid sees it everywhere
        inside = self._inside(C, pe, gq, gkind, ghalf, gaxis, gzt, gzb, gbody, gfloor, spheres, sphere_body,
                              np.repeat(np.arange(B), [len(g.spheres) for g in geoms]), B)
        for b in np.flatnonzero(inside >= 0):
            best[:, b * W:(b + 1) * W] = (np.array(near, np.float32).view(np.int32) & keep_mask) | (inside[b] + 1)
        return best

    @staticmethod
    def _entry_2d(E, c, q, kind, half, axis):
        """Horizontal entry distance (n,) of the 2-D rays c + s E (E: (n, 2)) into footprints; inf = miss."""
        m = c - q
        ee = E[:, 0] ** 2 + E[:, 1] ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            bb = m[:, 0] * E[:, 0] + m[:, 1] * E[:, 1]
            disc = bb * bb - ee * (m[:, 0] ** 2 + m[:, 1] ** 2 - half[:, 0] ** 2)
            s_c = (-bb - np.sqrt(np.maximum(disc, 0.0))) / ee
            ok_c = (disc >= 0) & (s_c >= 0)
            tin, tout = np.full(len(E), -np.inf), np.full(len(E), np.inf)
            for a, h in ((axis, half[:, 0]), (np.stack([-axis[:, 1], axis[:, 0]], 1), half[:, 1])):
                o = m[:, 0] * a[:, 0] + m[:, 1] * a[:, 1]
                g = E[:, 0] * a[:, 0] + E[:, 1] * a[:, 1]
                lo, hi = (-h - o) / g, (h - o) / g
                tin = np.maximum(tin, np.minimum(lo, hi))
                tout = np.minimum(tout, np.maximum(lo, hi))
            ok_r = (tin <= tout) & (tin >= 0)
        s = np.where(kind == _CIRCLE, np.where(ok_c, s_c, np.inf), np.where(ok_r, tin, np.inf))
        return s * np.sqrt(ee)

    def _prisms(self, kind, fast, k, j, C, Pf, Qe, Ah, gq, ghalf, gaxis, gzt, gzb, env_col, inv_up):
        """Depth (H, n) float32 of each pixel's entry into prism k[i] along column j[i]; inf = miss.

        ``fast``: the camera lies within every pair's depth slab and the prism reaches down to the floor
        plane, so a side entry is the hit unless the ray has passed over the top by then (``inv_up``:
        1 / d_z per column where the ray rises, -1e30 elsewhere); under the bottom the floor is nearer."""
        y, yy, f32 = self.y32, self.yy32, np.float32
        e = env_col[j]
        c = C[e]
        m = c[:, :2] - gq[k]
        Pj, Qj = Pf[j], Qe[j]
        col = lambda v: np.asarray(v, f32)  # noqa: E731  (one value per pair: broadcast along rows)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if kind == _CIRCLE:
                b0 = col(m[:, 0] * Pj[:, 0] + m[:, 1] * Pj[:, 1])
                b1 = col(m[:, 0] * Qj[:, 0] + m[:, 1] * Qj[:, 1])
                kk = col(m[:, 0] ** 2 + m[:, 1] ** 2 - ghalf[k, 0] ** 2)
                a = y * col(Ah[j, 1])
                a += col(Ah[j, 0])
                a += yy * col(Ah[j, 2])
                bq = y * b1
                bq += b0
                s = bq * bq
                s -= a * kk
                np.sqrt(s, out=s)
                if not fast:
                    t_out = s - bq
                    t_out /= a
                s += bq
                np.negative(s, out=s)
                s /= a
                t_in = s
                t_ok = None
            else:
                t_in = t_out = None
                for a_ in (gaxis[k], np.stack([-gaxis[k, 1], gaxis[k, 0]], 1)):
                    h = ghalf[k, 0] if t_in is None else ghalf[k, 1]
                    o = m[:, 0] * a_[:, 0] + m[:, 1] * a_[:, 1]
                    g = y * col(Qj[:, 0] * a_[:, 0] + Qj[:, 1] * a_[:, 1])
                    g += col(Pj[:, 0] * a_[:, 0] + Pj[:, 1] * a_[:, 1])
                    inv = np.reciprocal(g, out=g)
                    lo, hi = col(-h - o) * inv, col(h - o) * inv
                    mn = np.minimum(lo, hi)
                    mx = np.maximum(lo, hi, out=lo)
                    t_in = mn if t_in is None else np.maximum(t_in, mn, out=t_in)
                    t_out = mx if t_out is None else np.minimum(t_out, mx, out=t_out)
                t_ok = t_in <= t_out
            if fast:
                ok = t_in <= col(gzt[k] - c[:, 2]) * inv_up[:, j]
            else:
                inv = y * col(Qj[:, 2])
                inv += col(Pj[:, 2])
                np.reciprocal(inv, out=inv)
                za, zb = col(gzt[k] - c[:, 2]) * inv, col(gzb[k] - c[:, 2]) * inv
                np.maximum(t_in, np.minimum(za, zb), out=t_in)
                np.minimum(t_out, np.maximum(za, zb, out=za), out=t_out)
                ok = t_in <= t_out
            if t_ok is not None:
                ok &= t_ok
            ok &= t_in >= 0
            np.logical_not(ok, out=ok)                       # NaN (a miss) fails every comparison above
        return np.fmax(t_in, np.multiply(ok, _BIG, dtype=np.float32), out=t_in)

    def _spheres(self, rs, jcol, spheres, sphere_body, C, Pf, Qe, A3, env_col, Docc):
        """(flat pixel index, depth, body) of every (pixel, sphere) that the kept (rock, column) pairs can show:
        rs (n, 2) the rocks' sphere index ranges, jcol (n,) their columns, Docc the columns' occluder depth."""
        H, fy, cyk = self.H, self.camera.fy, self.camera.cy
        cnt = rs[:, 1] - rs[:, 0]
        pr = np.repeat(np.arange(len(rs)), cnt)
        sidx = np.repeat(rs[:, 0], cnt) + (np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        j = jcol[pr]
        w = spheres[sidx, :3] - C[env_col[j]]
        near = np.hypot(w[:, 0], w[:, 1]) - spheres[sidx, 3]
        vis = near < Docc[j]                                      # the sphere lies before the column's occluder
        sidx, j, w = sidx[vis], j[vis], w[vis]
        S, sb = spheres[sidx], sphere_body[sidx]
        r2 = S[:, 3] ** 2
        P, Qv = Pf[j], Qe[j]
        wP, wQ = np.cross(w, P), np.cross(w, Qv)
        # rows whose ray line passes within r of the centre: al + 2 be y + ga y^2 <= 0
        al = np.einsum("ni,ni->n", wP, wP) - r2 * A3[j, 0]
        be = np.einsum("ni,ni->n", wP, wQ) - r2 * 0.5 * A3[j, 1]
        ga = np.einsum("ni,ni->n", wQ, wQ) - r2 * A3[j, 2]
        disc = be * be - al * ga
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.maximum(disc, 0.0))
            y1, y2 = (-be - sq) / ga, (-be + sq) / ga
            lo = np.where(ga > 0, np.floor(y1 * fy + cyk) - 1, 0)
            hi = np.where(ga > 0, np.ceil(y2 * fy + cyk) + 2, H)
        lo = np.clip(np.nan_to_num(lo, nan=0), 0, H).astype(np.int64)
        hi = np.clip(np.nan_to_num(hi, nan=H), 0, H).astype(np.int64)
        hi = np.where((ga > 0) & (disc < 0), lo, hi)
        L = np.maximum(hi - lo, 0)
        n = int(L.sum())
        if n == 0:
            return None
        idx = np.repeat(np.arange(len(L)), L)
        row = np.repeat(lo, L) + (np.arange(n) - np.repeat(np.cumsum(L) - L, L))
        f32 = np.float32
        yv = self.y32[row, 0]
        b0 = np.einsum("ni,ni->n", w, P).astype(f32)[idx]
        b0 += yv * np.einsum("ni,ni->n", w, Qv).astype(f32)[idx]
        aa = A3[j, 2].astype(f32)[idx]
        aa *= yv
        aa += A3[j, 1].astype(f32)[idx]
        aa *= yv
        aa += A3[j, 0].astype(f32)[idx]
        kk = (np.einsum("ni,ni->n", w, w) - r2).astype(f32)[idx]
        d2 = b0 * b0
        d2 -= aa * kk
        with np.errstate(invalid="ignore"):
            t = b0 - np.sqrt(d2)
            t /= aa
            ok = t >= 0                                            # NaN (a miss) compares False
        return (row * len(env_col) + j[idx])[ok], t[ok], sb[idx][ok]

    @staticmethod
    def _inside(C, pe, q, kind, half, axis, zt, zb, body, floor_like, spheres, sphere_body, sphere_env, B):
        """(B,) body id of a solid that contains camera b's centre (NED), -1 if none. Below the top of the
        seafloor box, over its footprint, counts as inside it (the mesh above it is not a solid)."""
        c = C[pe]
        m = c[:, :2] - q
        o1 = m[:, 0] * axis[:, 0] + m[:, 1] * axis[:, 1]
        o2 = m[:, 1] * axis[:, 0] - m[:, 0] * axis[:, 1]
        in_fp = np.where(kind == _CIRCLE, o1 * o1 + o2 * o2 < half[:, 0] ** 2,
                         (np.abs(o1) <= half[:, 0]) & (np.abs(o2) <= half[:, 1]))
        solid = in_fp & (zt < zb) & (zt < c[:, 2]) & ((c[:, 2] < zb) | floor_like)
        out = np.full(B, -1, np.int64)
        out[pe[solid][::-1]] = body[solid][::-1]              # the first solid of each camera
        if len(spheres):
            hit = ((spheres[:, :3] - C[sphere_env]) ** 2).sum(1) < spheres[:, 3] ** 2
            e = sphere_env[hit]
            free = out[e] < 0
            out[e[free][::-1]] = sphere_body[hit][free][::-1]
        return out
