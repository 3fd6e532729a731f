"""Seeded procedural obstacle fields for the underwater backend (DESIGN.md §3.1).

A scene is data: a list of :class:`Obstacle` specs (kind, position, size, yaw, colour) drawn
from a :class:`SceneConfig` with ``numpy.random.default_rng(seed)``, so the same seed gives
the same scene on any machine; :func:`build_in_pybullet` turns it into static bodies.

Conventions
    * Positions are world **NED** metres (north, east, down); ``position`` is the centre of the
      obstacle's bounding box. ``yaw`` (rad) turns the obstacle's own x axis from north toward
      east (about NED down), as Fossen's psi.
    * ``size`` is the full extent (m) along the obstacle's own (x, y, down) axes: pillar
      ``(2r, 2r, h)``, box/wall ``(lx, ly, h)``, rock = bounding box of its spheres.
    * The field spans north ``[-length/2, length/2]`` and east ``[-width/2, width/2]``.
    * The vehicle moves in the depth band ``[z_min, z_max]`` (NED, z_min shallower). Every
      obstacle rises from the seafloor (``z_max + floor_margin``) to ``z_min - top_margin``
      (not above the surface), so none can be passed over or under inside the band.
    * Scene seeds come from :func:`uwrl.splits.split_seed` (train/val/test ranges):
      :func:`scene_for` does ``generate_scene(cfg, split_seed(split, offset))``.

Overlap is checked on 2-D footprints, each a capsule (segment + radius) that covers the
shape: exact for pillars, conservative for boxes and walls. Placement draws each obstacle at
most ``max_tries`` times; a field too full raises a one-line ``ValueError`` naming the setting.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from uwrl.splits import split_seed

from .mapping import dataclass_from_mapping
from .frames import euler_to_quat, ned_to_pybullet, quat_ned_to_pybullet

__all__ = ["SceneConfig", "Obstacle", "Scene", "generate_scene", "scene_for", "build_in_pybullet",
           "footprint", "KINDS"]

KINDS = ("pillar", "rock", "box", "wall", "boundary", "seafloor")
_MAX_COMPOUND = 16


@dataclass
class SceneConfig:
    """Difficulty and size settings of an obstacle field (metres, NED; counts per scene)."""

    length: float = 30.0                 # m, north extent of the field
    width: float = 30.0                  # m, east extent
    z_min: float = 0.5                   # m NED, top of the vehicle's depth band
    z_max: float = 4.5                   # m NED, bottom of the band
    top_margin: float = 0.5              # obstacles rise this far above z_min (clipped at the surface)
    floor_margin: float = 0.5            # seafloor this far below z_max
    seafloor: bool = True
    texture: bool = False                # procedural noise textures on every surface (uwrl.sim.textures):
                                         # self-supervised depth needs something to match between frames
    texture_tile: float = 2.0            # m, side of one seafloor texture tile
    texture_margin: float = 10.0         # m, the textured seafloor reaches this far past the field
    n_pillars: int = 10
    n_rocks: int = 5
    n_boxes: int = 5
    n_walls: int = 2
    density: Optional[float] = None      # pillars+rocks+boxes per 100 m^2; overrides the three counts,
                                         # split in their ratio (equal split if all three are 0)
    pillar_radius: tuple[float, float] = (0.2, 0.6)
    rock_radius: tuple[float, float] = (0.3, 0.8)     # radius of the spheres a rock column is made of
    box_size: tuple[float, float] = (0.5, 2.0)        # each footprint side
    wall_length: tuple[float, float] = (3.0, 8.0)
    wall_thickness: float = 0.3
    min_gap: float = 1.0                 # m, free space between footprints (a vehicle fits through)
    start: tuple[float, float] = (0.0, 0.0)           # m, (north, east) of the start point
    start_clear_radius: float = 3.0      # m, no obstacle footprint inside this circle
    enclose: bool = False                # four boundary walls along the field edges
    max_tries: int = 500                 # random draws per obstacle before giving up

    def __post_init__(self) -> None:
        for k in ("pillar_radius", "rock_radius", "box_size", "wall_length", "start"):
            setattr(self, k, tuple(float(v) for v in getattr(self, k)))
        def need(cond: bool, msg: str) -> None:
            if not cond:
                raise ValueError(f"scene: {msg}")
        need(self.length > 0 and self.width > 0, f"length and width must be > 0 m (got {self.length}, {self.width})")
        need(0 <= self.z_min < self.z_max, f"need 0 <= z_min < z_max (NED metres, got z_min={self.z_min}, z_max={self.z_max})")
        need(self.top_margin >= 0 and self.floor_margin > 0, "top_margin must be >= 0 and floor_margin > 0 m")
        for k in ("n_pillars", "n_rocks", "n_boxes", "n_walls", "max_tries"):
            need(int(getattr(self, k)) == getattr(self, k) and getattr(self, k) >= 0, f"{k} must be an integer >= 0")
        need(self.max_tries >= 1, "max_tries must be >= 1")
        need(self.density is None or self.density >= 0, f"density must be >= 0 per 100 m^2 (got {self.density})")
        for k in ("pillar_radius", "rock_radius", "box_size", "wall_length"):
            lo, hi = getattr(self, k)
            need(0 < lo <= hi, f"{k} must be (low, high) with 0 < low <= high (got {(lo, hi)})")
        need(self.texture_tile > 0 and self.texture_margin >= 0, "texture_tile must be > 0 and texture_margin >= 0 m")
        need(self.wall_thickness > 0 and self.min_gap >= 0 and self.start_clear_radius >= 0,
             "wall_thickness must be > 0, min_gap and start_clear_radius >= 0")
        need(abs(self.start[0]) <= self.length / 2 and abs(self.start[1]) <= self.width / 2,
             f"start {self.start} lies outside the {self.length} x {self.width} m field")

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | "SceneConfig" | None) -> "SceneConfig":
        """Build from a dict/DictConfig; an unknown key is a one-line error."""
        return dataclass_from_mapping(cls, m, "scene")

    @property
    def band_center(self) -> float:
        return 0.5 * (self.z_min + self.z_max)

    @property
    def floor_depth(self) -> float:
        return self.z_max + self.floor_margin

    @property
    def top_depth(self) -> float:
        return max(0.0, self.z_min - self.top_margin)


@dataclass(frozen=True)
class Obstacle:
    """One static obstacle (see the module docstring for the conventions)."""

    kind: str
    position: tuple[float, float, float]          # NED m, bounding-box centre
    size: tuple[float, float, float]              # m, full extents along own x, y, down
    yaw: float = 0.0                              # rad
    color: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    parts: tuple[tuple[float, float, float, float], ...] = ()   # rock spheres: (dx, dy, dz, r), own FRD axes

    def __post_init__(self) -> None:   # plain Python floats: hashable, comparable, serialisable
        if self.kind not in KINDS:
            raise ValueError(f"scene: unknown obstacle kind '{self.kind}' (fix: one of {', '.join(KINDS)})")
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        object.__setattr__(self, "size", tuple(float(v) for v in self.size))
        object.__setattr__(self, "yaw", float(self.yaw))
        object.__setattr__(self, "color", tuple(float(v) for v in self.color))
        object.__setattr__(self, "parts", tuple(tuple(float(v) for v in q) for q in self.parts))

    @property
    def top(self) -> float:
        return self.position[2] - self.size[2] / 2

    @property
    def bottom(self) -> float:
        return self.position[2] + self.size[2] / 2


@dataclass
class Scene:
    obstacles: list[Obstacle]
    config: SceneConfig
    seed: int

    def __len__(self) -> int:
        return len(self.obstacles)

    def __getitem__(self, i: int) -> Obstacle:
        return self.obstacles[i]

    def __iter__(self):
        return iter(self.obstacles)

    def indices(self, kind: str) -> list[int]:
        return [i for i, o in enumerate(self.obstacles) if o.kind == kind]

    @property
    def start(self) -> tuple[float, float]:
        return self.config.start


# ----------------------------------------------------------------------- footprints
def footprint(o: Obstacle) -> tuple[np.ndarray, np.ndarray, float]:
    """Capsule covering the obstacle's footprint: segment end points (2,), (2,) (north, east) and radius."""
    c = np.array(o.position[:2], np.float64)
    if o.kind in ("pillar", "rock"):
        return c, c.copy(), 0.5 * max(o.size[0], o.size[1])
    a, b = 0.5 * o.size[0], 0.5 * o.size[1]
    ang = o.yaw if a >= b else o.yaw + 0.5 * math.pi
    a, b = max(a, b), min(a, b)
    d = np.array([math.cos(ang), math.sin(ang)]) * (a - b)
    return c - d, c + d, b * math.sqrt(2.0)


def _seg_point_dist(p, a, b) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _seg_points_dists(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points p (k, 2) to segments a-b (k, 2) each: _seg_point_dist row by row."""
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    num = np.einsum("ij,ij->i", p - a, ab)
    t = np.where(den > 0.0, np.minimum(np.maximum(num / np.where(den > 0.0, den, 1.0), 0.0), 1.0), 0.0)
    q = p - (a + t[:, None] * ab)
    return np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1])


def _seg_segs_dists(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Distances from one segment a0-a1 (2,) to k segments b0-b1 (k, 2) in one pass: 0 where they
    cross, else the least end-point-to-segment distance (scene generation tests every candidate
    against every placed obstacle; one pass is ~10x faster than a loop of scalar tests)."""
    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])
    A0, A1 = np.broadcast_to(a0, b0.shape), np.broadcast_to(a1, b0.shape)
    d1, d2 = orient(b0, b1, A0), orient(b0, b1, A1)
    d3, d4 = orient(A0, A1, b0), orient(A0, A1, b1)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    k = len(b0)
    d = _seg_points_dists(np.concatenate([A0, A1, b0, b1]), np.concatenate([b0, b0, A0, A0]),
                          np.concatenate([b1, b1, A1, A1])).reshape(4, k).min(axis=0)
    return np.where(crossing, 0.0, d)


# ------------------------------------------------------------------------ generation
_COLORS = {
    "pillar": (0.55, 0.55, 0.52), "rock": (0.45, 0.40, 0.33), "box": (0.80, 0.55, 0.22),
    "wall": (0.60, 0.62, 0.66), "boundary": (0.50, 0.55, 0.60), "seafloor": (0.76, 0.70, 0.50),
}


def _counts(cfg: SceneConfig) -> tuple[dict[str, int], str]:
    """Counts per kind, and the name of the setting that controls them (for error messages)."""
    base = {"pillar": cfg.n_pillars, "rock": cfg.n_rocks, "box": cfg.n_boxes}
    if cfg.density is None:
        return base, ""
    total = int(round(cfg.density * cfg.length * cfg.width / 100.0))
    w = np.array([base["pillar"], base["rock"], base["box"]], np.float64)
    w = np.ones(3) if w.sum() == 0 else w
    raw = total * w / w.sum()
    n = np.floor(raw).astype(int)
    for i in np.argsort(-(raw - n), kind="stable")[: total - n.sum()]:   # largest remainders
        n[i] += 1
    return dict(zip(("pillar", "rock", "box"), (int(v) for v in n))), "density"


def generate_scene(cfg: SceneConfig | Mapping | None, seed: int) -> Scene:
    """Draw a scene. Same (cfg, seed) -> identical obstacles; raises ValueError if it cannot fit."""
    cfg = SceneConfig.from_mapping(cfg)
    rng = np.random.default_rng(int(seed))
    top, floor = cfg.top_depth, cfg.floor_depth
    height, zc = floor - top, 0.5 * (top + floor)
    L2, W2 = 0.5 * cfg.length, 0.5 * cfg.width
    start = np.array(cfg.start, np.float64)
    placed: list[Obstacle] = []
    counts, setting = _counts(cfg)
    most = cfg.n_walls + sum(counts.values())
    caps_a, caps_b, caps_r = np.zeros((most, 2)), np.zeros((most, 2)), np.zeros(most)   # placed footprints

    def color(kind: str) -> tuple[float, float, float, float]:
        c = np.clip(np.array(_COLORS[kind]) + rng.uniform(-0.06, 0.06, 3), 0.0, 1.0)
        return (float(c[0]), float(c[1]), float(c[2]), 1.0)

    def fits(o: Obstacle) -> bool:
        a, b, r = footprint(o)
        for p in (a, b):   # capsule inside the field
            if abs(p[0]) + r > L2 or abs(p[1]) + r > W2:
                return False
        if _seg_point_dist(start, a, b) - r < cfg.start_clear_radius:
            return False
        k = len(placed)
        return k == 0 or bool(np.all(_seg_segs_dists(a, b, caps_a[:k], caps_b[:k]) >= r + caps_r[:k] + cfg.min_gap))

    def draw(kind: str) -> Obstacle:
        n, e = rng.uniform(-L2, L2), rng.uniform(-W2, W2)
        yaw = float(rng.uniform(0.0, math.pi))
        if kind == "pillar":
            r = rng.uniform(*cfg.pillar_radius)
            return Obstacle(kind, (n, e, zc), (2 * r, 2 * r, height), 0.0, color(kind))
        if kind == "box":
            lx, ly = rng.uniform(*cfg.box_size, size=2)
            return Obstacle(kind, (n, e, zc), (lx, ly, height), yaw, color(kind))
        if kind == "wall":
            return Obstacle(kind, (n, e, zc), (rng.uniform(*cfg.wall_length), cfg.wall_thickness, height), yaw, color(kind))
        # rock: a column of overlapping spheres from the seafloor to the top, jittered sideways
        r = rng.uniform(*cfg.rock_radius)
        k = max(2, int(math.ceil(height / r)) + 1)
        radii = r * rng.uniform(0.85, 1.15, k)
        dz = np.linspace(top + radii[0], floor, k) - zc     # the top sphere touches the top depth
        jit = rng.uniform(-0.25 * r, 0.25 * r, (k, 2))
        parts = tuple((float(jit[i, 0]), float(jit[i, 1]), float(dz[i]), float(radii[i])) for i in range(k))
        half = float(np.max(np.hypot(jit[:, 0], jit[:, 1]) + radii))
        z0 = float(np.min(dz - radii)) + zc
        z1 = float(np.max(dz + radii)) + zc
        shifted = tuple((x, y, z - (0.5 * (z0 + z1) - zc), rr) for x, y, z, rr in parts)
        return Obstacle(kind, (n, e, 0.5 * (z0 + z1)), (2 * half, 2 * half, z1 - z0), 0.0, color(kind), shifted)

    plan = [("wall", cfg.n_walls, "n_walls"), ("box", counts["box"], setting or "n_boxes"),
            ("rock", counts["rock"], setting or "n_rocks"), ("pillar", counts["pillar"], setting or "n_pillars")]
    for kind, count, knob in plan:
        for i in range(count):
            for _ in range(cfg.max_tries):
                o = draw(kind)
                if fits(o):
                    caps_a[len(placed)], caps_b[len(placed)], caps_r[len(placed)] = footprint(o)
                    placed.append(o)
                    break
            else:
                raise ValueError(
                    f"scene: could not place {kind} {i + 1} of {count} without overlap after {cfg.max_tries} tries "
                    f"in a {cfg.length:g} x {cfg.width:g} m field (seed {seed}) "
                    f"(fix: lower {knob}, or min_gap/start_clear_radius, or enlarge length/width)")
    if cfg.enclose:
        t = cfg.wall_thickness
        for n, e, lx, ly in ((L2 + t / 2, 0.0, t, cfg.width + 2 * t), (-L2 - t / 2, 0.0, t, cfg.width + 2 * t),
                             (0.0, W2 + t / 2, cfg.length, t), (0.0, -W2 - t / 2, cfg.length, t)):
            placed.append(Obstacle("boundary", (n, e, zc), (lx, ly, height), 0.0, color("boundary")))
    if cfg.seafloor:
        margin = 60.0   # the floor reaches past the field so the camera sees no edge
        placed.append(Obstacle("seafloor", (0.0, 0.0, floor + 0.1), (cfg.length + 2 * margin, cfg.width + 2 * margin, 0.2),
                               0.0, color("seafloor")))
    return Scene(placed, cfg, int(seed))


def scene_for(cfg: SceneConfig | Mapping | None, split: str, offset: int = 0) -> Scene:
    """The scene with seed ``split_seed(split, offset)`` (train/val/test never overlap)."""
    return generate_scene(cfg, split_seed(split, offset))


# ------------------------------------------------------------------------- PyBullet
def build_in_pybullet(scene: Scene, client: int) -> dict[int, int]:
    """Create static bodies for the obstacles in PyBullet ``client``; returns {body_id: obstacle index}.

    One body per obstacle, except rocks with more than 16 spheres (several bodies, same index).
    With ``scene.config.texture`` every surface carries its kind's noise texture, tinted by the
    obstacle's colour, and the seafloor gets a tiled visual mesh over the field (the collision box stays).
    """
    import pybullet as p

    out: dict[int, int] = {}
    textures = _load_textures(scene, client) if scene.config.texture else {}
    for idx, o in enumerate(scene.obstacles):
        half = [0.5 * s for s in o.size]
        quat = quat_ned_to_pybullet(euler_to_quat(np.array([0.0, 0.0, o.yaw]))).tolist()
        base = ned_to_pybullet(np.array(o.position)).tolist()
        if o.kind == "rock":
            # PyBullet caps a compound shape at 16 children (more crashes it): one body per 16 spheres
            for k in range(0, len(o.parts), _MAX_COMPOUND):
                chunk = o.parts[k:k + _MAX_COMPOUND]
                pos = [ned_to_pybullet(np.array(q[:3])).tolist() for q in chunk]   # own FRD -> FLU: same flip
                radii = [q[3] for q in chunk]
                col = p.createCollisionShapeArray([p.GEOM_SPHERE] * len(chunk), radii=radii,
                                                  collisionFramePositions=pos, physicsClientId=client)
                vis = p.createVisualShapeArray([p.GEOM_SPHERE] * len(chunk), radii=radii, visualFramePositions=pos,
                                               rgbaColors=[o.color] * len(chunk), physicsClientId=client)
                out[int(p.createMultiBody(0.0, col, vis, base, quat, physicsClientId=client))] = idx
            continue
        if o.kind == "pillar":
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=half[0], height=o.size[2], physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=half[0], length=o.size[2], rgbaColor=o.color,
                                      physicsClientId=client)
        else:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=o.color, physicsClientId=client)
        out[int(p.createMultiBody(0.0, col, vis, base, quat, physicsClientId=client))] = idx
    for body, idx in list(out.items()) if textures else ():
        o = scene.obstacles[idx]
        p.changeVisualShape(body, -1, textureUniqueId=textures[o.kind], rgbaColor=_tint(o.color), physicsClientId=client)
        if o.kind == "seafloor":
            out[_textured_floor(scene, o, textures["seafloor"], client)] = idx
    return out


def _load_textures(scene: Scene, client: int) -> dict[str, int]:
    import pybullet as p

    from .textures import texture_path

    kinds = {o.kind for o in scene.obstacles}
    return {k: int(p.loadTexture(str(texture_path(k)), physicsClientId=client)) for k in kinds}


def _tint(color: Sequence[float]) -> list[float]:
    """The colour that, multiplied by a texture of mean ``textures.MEAN``, averages to ``color``."""
    from .textures import MEAN

    return [min(1.0, c / MEAN) for c in color[:3]] + [float(color[3])]


def _textured_floor(scene: Scene, floor: Obstacle, texture: int, client: int) -> int:
    """A visual-only tiled mesh 1 mm above the seafloor box's top, over the field plus
    ``texture_margin`` (one texture over the 150 m box would be a blur); returns its body id."""
    import pybullet as p

    from .textures import tiled_floor_mesh

    cfg = scene.config
    half = (0.5 * cfg.length + cfg.texture_margin, 0.5 * cfg.width + cfg.texture_margin)
    verts, idx, uvs, normals = tiled_floor_mesh(half, cfg.texture_tile)
    vis = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, uvs=uvs, normals=normals,
                              rgbaColor=_tint(floor.color), physicsClientId=client)
    top = floor.position[2] - 0.5 * floor.size[2] - 1e-3
    body = p.createMultiBody(0.0, -1, vis, ned_to_pybullet(np.array([0.0, 0.0, top])).tolist(), physicsClientId=client)
    p.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=client)
    return int(body)
