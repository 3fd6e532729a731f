"""Seeded scenes for the quadrotor backend (issue 16 §1): ``forest`` and ``indoor``, as data.

A scene is a list of :class:`QuadObstacle` (kind, NED bounding-box centre, size, yaw, colour) drawn with
``numpy.random.default_rng(seed)``: the same (config, seed) gives the same scene on any machine.
:func:`build_quad_scene` makes static PyBullet bodies of it; :meth:`QuadScene.footprints` and
:func:`occupancy_grid` give the 2-D footprints a planner or an expert needs.

Conventions (as :mod:`uwrl.sim.scenes`)
    * Positions are world NED metres; ``position`` is the centre of the bounding box, ``size`` its full
      extent along the obstacle's own (x, y, down) axes (a cylinder: (2r, 2r, h)); ``yaw`` turns its x
      axis from north toward east. The ground's top is at NED z = 0 (altitude 0).
    * The flight area spans north ``[0, length]`` and east ``[-width/2, width/2]``; the drone starts on
      the south edge (north 0) at ``start_altitude``, heading north; the goal is the north line.
    * No obstacle footprint lies within ``start_clear`` m of the south edge.

``forest`` (defaults 40 x 16 m): trunks of radius ``trunk_radius`` at ``density`` per 100 m^2 of the area
north of the start strip, every two trunk surfaces at least ``min_gap`` apart (so inflated by
``min_gap``/2 they never overlap, and a drone of that width always has a way north), trunks inside the
field, a textured ground reaching ``ground_margin`` past it.

``indoor`` (defaults 24 x 4 x 3 m): a corridor with side walls, ceiling and floor, a wall behind the
start and one ``end_margin`` past the goal line; axis-aligned boxes (against a wall or free) and
floor-to-ceiling pillars, footprints at least ``min_gap`` apart from each other and each either against
a wall or ``min_gap`` from it; a scene whose free space (inflated by ``min_gap``/2) does not connect the
start to the goal line is drawn again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from .frames import euler_to_quat, ned_to_pybullet, quat_ned_to_pybullet
from .mapping import dataclass_from_mapping

__all__ = ["QuadSceneConfig", "QuadObstacle", "QuadScene", "generate_quad_scene", "build_quad_scene",
           "occupancy_grid", "visual_pieces", "quad_body_ids", "SCENE_KINDS"]

SCENE_KINDS = ("forest", "indoor")
_DEFAULT_SIZE = {"forest": (40.0, 16.0), "indoor": (24.0, 4.0)}      # m (length north, width east), issue 16 §1
_COLORS = {"trunk": (0.42, 0.32, 0.22), "ground": (0.36, 0.42, 0.26), "floor": (0.62, 0.58, 0.52),
           "wall": (0.74, 0.72, 0.68), "ceiling": (0.85, 0.85, 0.83), "box": (0.70, 0.50, 0.25),
           "pillar": (0.55, 0.55, 0.58)}
_TEXTURE = {"trunk": "rock", "ground": "seafloor", "floor": "seafloor", "wall": "wall", "ceiling": "boundary",
            "box": "box", "pillar": "pillar"}       # uwrl.sim.textures noise per surface kind
_CYLINDERS = ("trunk", "pillar")
_SOLID = ("trunk", "box", "pillar", "wall")         # kinds with a footprint in the flight band


@dataclass
class QuadSceneConfig:
    """Scene kind and its settings (metres; counts per scene). None = the kind's default."""

    kind: str = "forest"                     # forest | indoor
    length: Optional[float] = None           # m north (forest 40, indoor 24)
    width: Optional[float] = None            # m east (forest 16, indoor 4)
    height: float = 3.0                      # m, indoor ceiling height
    trunk_height: float = 12.0               # m, estimate: well above the 1.5 m flight altitude and the
                                             # camera's upper field of view at close range
    trunk_radius: tuple[float, float] = (0.15, 0.4)   # m, issue 16 §1
    density: float = 15.0                    # trunks per 100 m^2, issue 16 §1
    min_gap: float = 1.2                     # m, free space between footprints (issue 16 §1)
    start_clear: float = 3.0                 # m north of the south edge with no obstacle
    start_altitude: float = 1.5              # m, issue 16 §4 (flown 1.5 m up)
    n_boxes: int = 6                         # indoor, estimate (a cluttered corridor that stays passable)
    n_pillars: int = 4                       # indoor
    box_size: tuple[float, float] = (0.4, 1.2)        # m, each footprint side (indoor)
    box_height: tuple[float, float] = (0.5, 2.0)      # m (indoor)
    pillar_radius: tuple[float, float] = (0.1, 0.25)  # m (indoor)
    wall_thickness: float = 0.2              # m
    end_margin: float = 2.0                  # m, indoor end wall past the goal line
    ground_margin: float = 25.0              # m, the forest ground reaches this far past the field
    texture: bool = True                     # noise textures (uwrl.sim.textures) on every surface
    texture_tile: float = 2.0                # m, side of one ground texture tile
    max_tries: int = 2000                    # draws per obstacle before giving up

    def __post_init__(self) -> None:
        if self.kind not in SCENE_KINDS:
            raise ValueError(f"quad scene: unknown kind '{self.kind}' (fix: scene.kind= one of {', '.join(SCENE_KINDS)})")
        L, W = _DEFAULT_SIZE[self.kind]
        self.length = float(L if self.length is None else self.length)
        self.width = float(W if self.width is None else self.width)
        for k in ("trunk_radius", "box_size", "box_height", "pillar_radius"):
            lo, hi = (float(v) for v in getattr(self, k))
            if not 0 < lo <= hi:
                raise ValueError(f"quad scene: {k} must be (low, high) with 0 < low <= high m (got {(lo, hi)})")
            setattr(self, k, (lo, hi))
        if self.length <= self.start_clear or self.width <= 0:
            raise ValueError(f"quad scene: need length > start_clear and width > 0 m (got {self.length}, {self.width})")
        if self.min_gap <= 0 or self.density < 0 or self.start_clear < 0:
            raise ValueError("quad scene: min_gap must be > 0 m, density and start_clear >= 0 (fix: e.g. the defaults)")
        if not 0 < self.start_altitude < (self.height if self.kind == "indoor" else self.trunk_height):
            raise ValueError(f"quad scene: start_altitude {self.start_altitude} m must lie between the ground and the "
                             f"{'ceiling' if self.kind == 'indoor' else 'trunk tops'} (fix: e.g. 1.5)")
        if self.kind == "indoor" and 2 * self.box_size[1] + self.min_gap > self.width:
            raise ValueError(f"quad scene: boxes up to {self.box_size[1]} m leave no {self.min_gap} m gap in a "
                             f"{self.width} m corridor (fix: smaller box_size or min_gap)")

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any] | "QuadSceneConfig" | None) -> "QuadSceneConfig":
        return dataclass_from_mapping(cls, m, "quad scene")


@dataclass(frozen=True)
class QuadObstacle:
    kind: str                                       # trunk | pillar | box | wall | ceiling | ground | floor
    position: tuple[float, float, float]            # NED m, bounding-box centre
    size: tuple[float, float, float]                # m, full extents along own x, y, down
    yaw: float = 0.0                                # rad
    color: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)

    @property
    def radius(self) -> float:
        """Footprint radius of a cylinder (m)."""
        return 0.5 * self.size[0]


@dataclass
class QuadScene:
    obstacles: list[QuadObstacle]
    config: QuadSceneConfig
    seed: int
    attempts: int = 1                               # draws it took (indoor connectivity rejections + 1)

    def __len__(self) -> int:
        return len(self.obstacles)

    def __iter__(self):
        return iter(self.obstacles)

    def __getitem__(self, i: int) -> QuadObstacle:
        return self.obstacles[i]

    def indices(self, kind: str) -> list[int]:
        return [i for i, o in enumerate(self.obstacles) if o.kind == kind]

    @property
    def start_position(self) -> np.ndarray:
        """The drone's start (NED m): the middle of the south edge at ``start_altitude``."""
        return np.array([0.0, 0.0, -self.config.start_altitude])

    @property
    def goal_north(self) -> float:
        return float(self.config.length)

    def footprints(self) -> dict[str, np.ndarray]:
        """2-D footprints (north, east, m) of the obstacles that reach the flight band: ``circles`` (k, 3)
        (north, east, radius) and ``rectangles`` (j, 4, 2) corner points, with ``circle_index`` and
        ``rectangle_index`` into ``obstacles``."""
        circ, ci, rect, ri = [], [], [], []
        for i, o in enumerate(self.obstacles):
            if o.kind not in _SOLID:
                continue
            if o.kind in _CYLINDERS:
                circ.append((o.position[0], o.position[1], o.radius))
                ci.append(i)
            else:
                c, s = math.cos(o.yaw), math.sin(o.yaw)
                hx, hy = 0.5 * o.size[0], 0.5 * o.size[1]
                pts = [(o.position[0] + c * x - s * y, o.position[1] + s * x + c * y)
                       for x, y in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
                rect.append(pts)
                ri.append(i)
        return {"circles": np.array(circ, np.float64).reshape(-1, 3), "circle_index": np.array(ci, int),
                "rectangles": np.array(rect, np.float64).reshape(-1, 4, 2), "rectangle_index": np.array(ri, int)}

    def min_gap(self) -> float:
        """Smallest surface distance (m) between two trunks/pillars (inf with fewer than two)."""
        c = self.footprints()["circles"]
        if len(c) < 2:
            return math.inf
        d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1]) - c[:, None, 2] - c[None, :, 2]
        d[np.diag_indices(len(c))] = np.inf
        return float(d.min())


def occupancy_grid(scene: QuadScene, cell: float = 0.05, margin: float = 0.0):
    """Boolean grid (north rows, east columns) of the footprints over the area (plus ``margin`` m each
    side); returns (grid, origin (north, east) of cell (0, 0)'s centre, cell). Corridor walls count."""
    cfg = scene.config
    n0, e0 = -margin, -0.5 * cfg.width - margin
    rows = int(math.ceil((cfg.length + 2 * margin) / cell))
    cols = int(math.ceil((cfg.width + 2 * margin) / cell))
    N = n0 + (np.arange(rows) + 0.5) * cell
    E = e0 + (np.arange(cols) + 0.5) * cell
    NN, EE = np.meshgrid(N, E, indexing="ij")
    occ = np.zeros((rows, cols), bool)
    fp = scene.footprints()
    for n, e, r in fp["circles"]:
        occ |= (NN - n) ** 2 + (EE - e) ** 2 <= r * r
    for i, idx in enumerate(fp["rectangle_index"]):
        o = scene.obstacles[idx]
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        dn, de = NN - o.position[0], EE - o.position[1]
        x, y = c * dn + s * de, -s * dn + c * de
        occ |= (np.abs(x) <= 0.5 * o.size[0]) & (np.abs(y) <= 0.5 * o.size[1])
    return occ, (float(N[0]), float(E[0])), float(cell)


def _color(kind: str, rng) -> tuple[float, float, float, float]:
    c = np.clip(np.array(_COLORS[kind]) + rng.uniform(-0.05, 0.05, 3), 0.0, 1.0)
    return (float(c[0]), float(c[1]), float(c[2]), 1.0)


def _forest(cfg: QuadSceneConfig, rng, seed: int) -> list[QuadObstacle]:
    L, W, h = cfg.length, cfg.width, cfg.trunk_height
    count = int(round(cfg.density * (L - cfg.start_clear) * W / 100.0))
    xy = np.zeros((count, 2))
    rad = np.zeros(count)
    out: list[QuadObstacle] = []
    for i in range(count):
        for _ in range(cfg.max_tries):
            r = rng.uniform(*cfg.trunk_radius)
            n = rng.uniform(cfg.start_clear + r, L - r)
            e = rng.uniform(-0.5 * W + r, 0.5 * W - r)
            if i == 0 or np.all(np.hypot(xy[:i, 0] - n, xy[:i, 1] - e) - rad[:i] - r >= cfg.min_gap):
                break
        else:
            raise ValueError(f"quad scene: could not place trunk {i + 1} of {count} with a {cfg.min_gap} m gap after "
                             f"{cfg.max_tries} tries in a {L:g} x {W:g} m forest (seed {seed}) "
                             f"(fix: lower density or min_gap, or enlarge length/width)")
        xy[i], rad[i] = (n, e), r
        out.append(QuadObstacle("trunk", (n, e, -0.5 * h), (2 * r, 2 * r, h), 0.0, _color("trunk", rng)))
    g = cfg.ground_margin
    out.append(QuadObstacle("ground", (0.5 * L, 0.0, 0.1), (L + 2 * g, W + 2 * g, 0.2), 0.0, _color("ground", rng)))
    return out


def _rect_circle_gap(rc, half, c, r) -> float:
    d = np.maximum(np.abs(np.asarray(c) - rc) - half, 0.0)
    return float(np.hypot(*d) - r)


def _rect_rect_gap(c1, h1, c2, h2) -> float:
    d = np.maximum(np.abs(np.asarray(c1) - c2) - h1 - h2, 0.0)
    return float(np.hypot(*d))


def _indoor_once(cfg: QuadSceneConfig, rng, seed: int) -> list[QuadObstacle]:
    L, W, H, t, gap = cfg.length, cfg.width, cfg.height, cfg.wall_thickness, cfg.min_gap
    shapes: list[tuple[str, np.ndarray, Any]] = []     # ("rect", centre, half) | ("circ", centre, r)
    out: list[QuadObstacle] = []

    def fits(kind, c, s) -> bool:
        if kind == "rect":
            lo, hi = c[1] - s[1], c[1] + s[1]
        else:
            lo, hi = c[1] - s, c[1] + s
        left, right = lo + 0.5 * W, 0.5 * W - hi       # gaps to the walls
        if min(left, right) < -1e-9 or not ((left < 1e-9 or left >= gap) and (right < 1e-9 or right >= gap)):
            return False
        if max(left, right) < gap:
            return False
        for k2, c2, s2 in shapes:
            if kind == "rect" and k2 == "rect":
                d = _rect_rect_gap(c, s, c2, s2)
            elif kind == "rect":
                d = _rect_circle_gap(c, s, c2, s2)
            elif k2 == "rect":
                d = _rect_circle_gap(c2, s2, c, s)
            else:
                d = float(np.hypot(*(c - c2)) - s - s2)
            if d < gap:
                return False
        return True

    for i in range(cfg.n_boxes + cfg.n_pillars):
        box = i < cfg.n_boxes
        for _ in range(cfg.max_tries):
            if box:
                half = 0.5 * rng.uniform(*cfg.box_size, size=2)
                side = rng.integers(3)          # 0 free, 1 against the west wall, 2 against the east wall
                e = (rng.uniform(-0.5 * W + half[1], 0.5 * W - half[1]) if side == 0
                     else (-0.5 * W + half[1]) if side == 1 else (0.5 * W - half[1]))
                c = np.array([rng.uniform(cfg.start_clear + half[0], L - half[0]), e])
                if fits("rect", c, half):
                    hz = rng.uniform(*cfg.box_height)
                    out.append(QuadObstacle("box", (c[0], c[1], -0.5 * hz), (2 * half[0], 2 * half[1], hz), 0.0,
                                            _color("box", rng)))
                    shapes.append(("rect", c, half))
                    break
            else:
                r = rng.uniform(*cfg.pillar_radius)
                c = np.array([rng.uniform(cfg.start_clear + r, L - r), rng.uniform(-0.5 * W + r, 0.5 * W - r)])
                if fits("circ", c, r):
                    out.append(QuadObstacle("pillar", (c[0], c[1], -0.5 * H), (2 * r, 2 * r, H), 0.0, _color("pillar", rng)))
                    shapes.append(("circ", c, r))
                    break
        else:
            raise ValueError(f"quad scene: could not place indoor {'box' if box else 'pillar'} {i + 1} with a {gap} m "
                             f"gap after {cfg.max_tries} tries (seed {seed}) (fix: lower n_boxes/n_pillars or min_gap)")
    n_lo, n_hi = -1.5, L + cfg.end_margin                 # behind the start, past the goal line
    span, mid = n_hi - n_lo, 0.5 * (n_lo + n_hi)
    col = _color("wall", rng)
    for e in (-0.5 * W - 0.5 * t, 0.5 * W + 0.5 * t):
        out.append(QuadObstacle("wall", (mid, e, -0.5 * H), (span, t, H), 0.0, col))
    for n in (n_lo - 0.5 * t, n_hi + 0.5 * t):
        out.append(QuadObstacle("wall", (n, 0.0, -0.5 * H), (t, W + 2 * t, H), 0.0, col))
    out.append(QuadObstacle("ceiling", (mid, 0.0, -H - 0.5 * t), (span + 2 * t, W + 2 * t, t), 0.0, _color("ceiling", rng)))
    out.append(QuadObstacle("floor", (mid, 0.0, 0.5 * t), (span + 2 * t, W + 2 * t, t), 0.0, _color("floor", rng)))
    return out


def _connected(scene: QuadScene) -> bool:
    """Free space, footprints inflated by min_gap/2, joins the start to the goal line (4-neighbour flood fill)."""
    import cv2

    cfg = scene.config
    occ, _, cell = occupancy_grid(scene, cell=0.05)
    k = int(math.ceil(0.5 * cfg.min_gap / cell))
    grown = cv2.dilate(occ.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1))) > 0
    grown[:, :k] = grown[:, -k:] = True             # the side walls, inflated
    _, lab = cv2.connectedComponents((~grown).astype(np.uint8), connectivity=4)
    south, north = set(lab[0][lab[0] > 0].tolist()), set(lab[-1][lab[-1] > 0].tolist())
    return bool(south & north)


def generate_quad_scene(cfg: QuadSceneConfig | Mapping | None, seed: int) -> QuadScene:
    """Draw scene ``seed``; same (cfg, seed) -> identical obstacles; a one-line ValueError if it cannot fit."""
    cfg = QuadSceneConfig.from_mapping(cfg)
    rng = np.random.default_rng(int(seed))
    if cfg.kind == "forest":
        return QuadScene(_forest(cfg, rng, seed), cfg, int(seed))
    for attempt in range(1, 51):
        scene = QuadScene(_indoor_once(cfg, rng, seed), cfg, int(seed), attempt)
        if _connected(scene):
            return scene
    raise ValueError(f"quad scene: 50 indoor draws of seed {seed} left no {cfg.min_gap} m passage "
                     f"(fix: lower n_boxes/n_pillars or min_gap)")


def visual_pieces(o: QuadObstacle, cfg: QuadSceneConfig) -> list[tuple[np.ndarray, tuple[float, float, float]]]:
    """The boxes (NED centre, full size along the obstacle's axes) that :func:`build_quad_scene` makes one
    body each of, in creation order: the obstacle itself, or with ``texture`` a wall or ceiling longer than
    1.5 tiles cut into equal ``texture_tile``-long pieces along its long side (one texture stretched over a
    27 m wall is streaks)."""
    if not (cfg.texture and o.kind in ("wall", "ceiling") and max(o.size[:2]) > 1.5 * cfg.texture_tile):
        return [(np.array(o.position, np.float64), tuple(o.size))]
    axis = 0 if o.size[0] >= o.size[1] else 1
    k = int(math.ceil(o.size[axis] / cfg.texture_tile))
    piece = list(o.size)
    piece[axis] = o.size[axis] / k
    c, s_ = math.cos(o.yaw), math.sin(o.yaw)
    out = []
    for j in range(k):
        off = (j + 0.5) * piece[axis] - 0.5 * o.size[axis]
        dn, de = (c * off, s_ * off) if axis == 0 else (-s_ * off, c * off)
        out.append((np.array([o.position[0] + dn, o.position[1] + de, o.position[2]]), tuple(piece)))
    return out


def quad_body_ids(scene: QuadScene) -> dict[int, list[int]]:
    """Obstacle index -> its PyBullet body ids as :func:`build_quad_scene` creates them in a fresh client:
    one per :func:`visual_pieces` box, then (textured ground or floor) its tiled mesh."""
    out: dict[int, list[int]] = {}
    nxt = 0
    for i, o in enumerate(scene.obstacles):
        n = len(visual_pieces(o, scene.config)) + (1 if scene.config.texture and o.kind in ("ground", "floor") else 0)
        out[i] = list(range(nxt, nxt + n))
        nxt += n
    return out


def build_quad_scene(scene: QuadScene, client: int) -> dict[int, int]:
    """Static PyBullet bodies for the scene in ``client``; returns {body_id: obstacle index}. With
    ``config.texture`` each surface carries its kind's noise texture and the ground a tiled visual mesh."""
    import pybullet as p

    from .textures import MEAN, texture_path, tiled_floor_mesh

    cfg = scene.config
    out: dict[int, int] = {}
    tex: dict[str, int] = {}
    if cfg.texture:
        for k in {o.kind for o in scene.obstacles}:
            tex[k] = int(p.loadTexture(str(texture_path(_TEXTURE[k])), physicsClientId=client))

    def tint(c):
        return [min(1.0, v / MEAN) for v in c[:3]] + [float(c[3])] if cfg.texture else list(c)

    for idx, o in enumerate(scene.obstacles):
        pieces = visual_pieces(o, cfg)
        if len(pieces) > 1:
            for centre, size in pieces:
                half = [0.5 * v for v in size]
                col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=tint(o.color), physicsClientId=client)
                quat = quat_ned_to_pybullet(euler_to_quat(np.array([0.0, 0.0, o.yaw]))).tolist()
                body = int(p.createMultiBody(0.0, col, vis, ned_to_pybullet(centre).tolist(), quat, physicsClientId=client))
                p.changeVisualShape(body, -1, textureUniqueId=tex[o.kind], physicsClientId=client)
                out[body] = idx
            continue
        half = [0.5 * s for s in o.size]
        quat = quat_ned_to_pybullet(euler_to_quat(np.array([0.0, 0.0, o.yaw]))).tolist()
        base = ned_to_pybullet(np.array(o.position)).tolist()
        if o.kind in _CYLINDERS:
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=half[0], height=o.size[2], physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=half[0], length=o.size[2], rgbaColor=tint(o.color),
                                      physicsClientId=client)
        else:
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=tint(o.color), physicsClientId=client)
        body = int(p.createMultiBody(0.0, col, vis, base, quat, physicsClientId=client))
        out[body] = idx
        if cfg.texture:
            p.changeVisualShape(body, -1, textureUniqueId=tex[o.kind], physicsClientId=client)
        if cfg.texture and o.kind in ("ground", "floor"):      # one texture over the whole box is a blur: tile it
            verts, ind, uvs, normals = tiled_floor_mesh((0.5 * o.size[0], 0.5 * o.size[1]), cfg.texture_tile)
            v = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=ind, uvs=uvs, normals=normals,
                                    rgbaColor=tint(o.color), physicsClientId=client)
            top = np.array([o.position[0], o.position[1], o.position[2] - 0.5 * o.size[2] - 1e-3])
            b2 = int(p.createMultiBody(0.0, -1, v, ned_to_pybullet(top).tolist(), physicsClientId=client))
            p.changeVisualShape(b2, -1, textureUniqueId=tex[o.kind], physicsClientId=client)
            out[b2] = idx
    return out
