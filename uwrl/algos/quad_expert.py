"""Privileged map expert of the quadrotor tasks (``algo=quad_expert``, issue 16 §4): the oracle row of
the closed-loop table and the label source of the waypoint dataset.

It reads the scene's obstacle footprints and the drone's true pose from the task core
(:meth:`QuadExpert.attach_core`), never the camera:

1. **Inflated map** (once per scene): the footprints on a ``cell`` grid (``footprint_grid``), the
   field's east and west edges counting as walls; ``cv2.distanceTransform`` gives every free cell's
   distance to the nearest occupied one, and cells closer than ``inflation`` (0.31 m: half the expert's
   0.62 m corridor, issue 16 §4) are blocked. The transform runs on a grid of half the planning cell
   and each planning cell takes the smallest distance of its four sub-cells plus the discretisation
   bound, so every free cell keeps the inflation and the map errs on the safe side by <= 0.07 m.
2. **Wavefront** (once per scene): cost-to-goal from the north line over 8 neighbours (straight 1,
   diagonal sqrt 2 cells), each edge costing its length times the mean cost per metre of its two cells
   (1 free, ``blocked_cost`` blocked, so the field is finite everywhere and a drone inside the
   inflation is led out), all cells relaxed at once (NumPy) until nothing changes.
3. **Path**: steepest descent of the cost (the neighbour with the largest drop per metre) from the
   drone's cell to the north line, then shortcut
   (each point joined to the farthest later one in line of sight over free cells), extended
   ``lookahead`` past the line. Re-planned from the present position when the drone is more than
   ``replan_distance`` off it or its env was reset.
4. **Command** (every policy step): the path point ``lookahead`` (1.5 m: 1 s at 1.5 m/s) past the
   drone's projection on the path, at ``altitude`` (the task's 1.5 m), as the label: that point in the
   yaw frame plus the path's heading there relative to the present yaw as a quaternion
   (:meth:`QuadExpert.waypoints`). ``quad_waypoint`` takes the label as its action; ``quad_obstacle``
   flies toward the same point by pure pursuit (yaw rate ``2 v sin(e) / lookahead`` for heading error
   ``e``, the forward speed ``speed cos e``, the climb rate ``altitude_gain`` x the altitude error).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from uwrl.algos.core_policy import CorePolicy
from uwrl.checks import require
from uwrl.registry import ALGOS

__all__ = ["QuadExpertConfig", "QuadExpert", "ScenePlan", "footprint_grid"]

_MOVES = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass
class QuadExpertConfig:
    """Privileged map expert of the quadrotor tasks (uwrl.algos.quad_expert)."""
    cell: float = 0.1                 # m, planning grid (the distance transform runs at cell / 2)
    inflation: float = 0.31           # m, footprints inflated by half the 0.62 m expert corridor (issue 16 §4)
    blocked_cost: float = 50.0        # cost per metre inside the inflation (1 in free space)
    lookahead: float = 1.5            # m along the path: the label point, 1 s ahead at 1.5 m/s (issue 16 §4)
    speed: float = 1.5                # m/s, the obstacle task's cruise speed (issue 16 §4)
    replan_distance: float = 0.5      # m off the path that triggers a re-plan from the present position
    behind: float = 3.0               # m, the grid reaches this far south of the start line
    altitude_gain: float = 1.0        # 1/s, obstacle task: climb rate per metre of altitude error

    def __post_init__(self) -> None:
        require(self.cell > 0 and self.lookahead > 0 and self.speed > 0,
                "algo: cell, lookahead and speed must be > 0 (fix: e.g. the defaults)")
        require(self.inflation >= 0 and self.replan_distance > 0 and self.behind >= 0 and self.altitude_gain >= 0,
                "algo: inflation, behind and altitude_gain must be >= 0 and replan_distance > 0")
        require(self.blocked_cost >= 1, f"algo.blocked_cost must be >= 1 (got {self.blocked_cost})")


def footprint_grid(scene, cell: float, north_lo: float, north_hi: float, half_width: float):
    """Boolean grid (north rows, east columns) of cell centres inside an obstacle footprint over
    north [north_lo, north_hi], east [-half_width, half_width]; returns (grid, centre of cell (0, 0)).
    ``occupancy_grid``'s rule, each footprint rasterised in its own bounding window only."""
    rows = int(math.ceil((north_hi - north_lo) / cell))
    cols = int(math.ceil(2 * half_width / cell))
    n0, e0 = north_lo + 0.5 * cell, -half_width + 0.5 * cell
    occ = np.zeros((rows, cols), bool)

    def window(n, e, reach):
        i0, i1 = max(int((n - reach - n0) / cell), 0), min(int((n + reach - n0) / cell) + 2, rows)
        j0, j1 = max(int((e - reach - e0) / cell), 0), min(int((e + reach - e0) / cell) + 2, cols)
        if i0 >= i1 or j0 >= j1:
            return None
        N = n0 + np.arange(i0, i1)[:, None] * cell
        E = e0 + np.arange(j0, j1)[None, :] * cell
        return (slice(i0, i1), slice(j0, j1)), N - n, E - e

    fp = scene.footprints()
    for n, e, r in fp["circles"]:
        w = window(n, e, r)
        if w is not None:
            sl, dn, de = w
            occ[sl] |= dn ** 2 + de ** 2 <= r * r
    for idx in fp["rectangle_index"]:
        o = scene.obstacles[idx]
        hx, hy = 0.5 * o.size[0], 0.5 * o.size[1]
        w = window(o.position[0], o.position[1], math.hypot(hx, hy))
        if w is not None:
            sl, dn, de = w
            cy, sy = math.cos(o.yaw), math.sin(o.yaw)
            x, y = cy * dn + sy * de, -sy * dn + cy * de
            occ[sl] |= (np.abs(x) <= hx) & (np.abs(y) <= hy)
    return occ, (n0, e0)


class ScenePlan:
    """Inflated map and cost-to-goal of one scene; :meth:`path` from any position."""

    def __init__(self, scene, cfg: QuadExpertConfig):
        import cv2

        self.cfg = cfg
        c = float(cfg.cell)
        half_w = 0.5 * float(scene.config.width)
        self.goal = float(scene.config.length)
        fine = 0.5 * c
        occ, (n0, e0) = footprint_grid(scene, fine, -cfg.behind - 2 * c, self.goal + 2 * c, half_w + 2 * c)
        east = e0 + np.arange(occ.shape[1]) * fine
        occ[:, np.abs(east) > half_w] = True           # beyond the field's edges: walls for the planner
        dist = cv2.distanceTransform((~occ).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * fine
        R, C = occ.shape[0] // 2, occ.shape[1] // 2
        dist = dist[:2 * R, :2 * C].reshape(R, 2, C, 2).min(axis=(1, 3))
        self.north0, self.east0 = n0 + 0.5 * fine, e0 + 0.5 * fine       # centre of planning cell (0, 0)
        # a planning centre is fine / sqrt 2 from its sub-cells' centres, and a sub-cell centre at transform
        # distance d from an occupied centre is at least d - fine / sqrt 2 from the surface: so every free
        # planning centre keeps the inflation
        self.blocked = dist < cfg.inflation + math.sqrt(2.0) * fine
        self.cost_per_m = np.where(self.blocked, cfg.blocked_cost, 1.0)
        north = self.north0 + np.arange(R) * c
        self.goal_rows = north >= self.goal
        self.cost = self._wavefront()

    def _wavefront(self) -> np.ndarray:
        """Cost-to-goal: every cell takes the cheapest of its 8 neighbours plus the edge, all cells at
        once, until nothing changes (as many rounds as the longest path has cells: ~0.5 s a forest)."""
        c = self.cfg.cell
        w = self.cost_per_m
        R, C = w.shape
        cost = np.where(self.goal_rows[:, None], 0.0, np.full((R, C), np.inf))
        pad_w = np.pad(w, 1, constant_values=np.inf)
        edges = [0.5 * (w + pad_w[1 + di:1 + di + R, 1 + dj:1 + dj + C]) * c * math.hypot(di, dj) for di, dj in _MOVES]
        for _ in range(4 * R * C):
            pad = np.pad(cost, 1, constant_values=np.inf)
            new = cost
            for (di, dj), e in zip(_MOVES, edges):
                new = np.minimum(new, pad[1 + di:1 + di + R, 1 + dj:1 + dj + C] + e)
            if np.array_equal(new, cost):
                break
            cost = new
        return cost

    def cell_of(self, north: float, east: float) -> tuple[int, int]:
        R, C = self.cost.shape
        i = int(round((north - self.north0) / self.cfg.cell))
        j = int(round((east - self.east0) / self.cfg.cell))
        return min(max(i, 0), R - 1), min(max(j, 0), C - 1)

    def _centre(self, i: int, j: int) -> tuple[float, float]:
        return self.north0 + i * self.cfg.cell, self.east0 + j * self.cfg.cell

    def _visible(self, a, b) -> bool:
        """The segment a -> b (cells) crosses only free cells."""
        k = int(math.ceil(2 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))) + 1
        ii = np.rint(np.linspace(a[0], b[0], k)).astype(int)
        jj = np.rint(np.linspace(a[1], b[1], k)).astype(int)
        return not self.blocked[ii, jj].any()

    def path(self, north: float, east: float) -> np.ndarray:
        """(K, 2) polyline (north, east) m from the position to ``lookahead`` past the north line."""
        R, C = self.cost.shape
        i, j = self.cell_of(north, east)
        cells = [(i, j)]
        for _ in range(R * C):
            if self.goal_rows[i]:
                break
            best, nxt = 0.0, None      # the largest cost drop per metre: by the cost alone, a diagonal cell of
            for di, dj in _MOVES:      # the same row as the straight one would tie, and in the open the path ran 45 deg
                a, b = i + di, j + dj
                if 0 <= a < R and 0 <= b < C:
                    drop = (self.cost[i, j] - self.cost[a, b]) / math.hypot(di, dj)
                    if drop > best:
                        best, nxt = drop, (a, b)
            if nxt is None:
                break
            i, j = nxt
            cells.append(nxt)
        keep = [0]                              # shortcut: the farthest visible cell, greedily
        while keep[-1] < len(cells) - 1:
            a = keep[-1]
            b = a + 1
            while b + 1 < len(cells) and self._visible(cells[a], cells[b + 1]):
                b += 1
            keep.append(b)
        pts = [self._centre(*cells[k]) for k in keep]
        pts[0] = (north, east)
        end_n, end_e = pts[-1]
        pts.append((max(end_n, self.goal) + self.cfg.lookahead + 1.0, end_e))
        return np.array(pts, np.float64)


def _project(path: np.ndarray, p: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(arc length of the closest point, its distance, cumulative arc lengths) of ``p`` on the polyline."""
    seg = np.diff(path, axis=0)
    L = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
    cum = np.concatenate([[0.0], np.cumsum(L)])
    t = np.clip(((p - path[:-1]) * seg).sum(1) / L ** 2, 0.0, 1.0)
    q = path[:-1] + t[:, None] * seg
    d = np.hypot(*(q - p).T)
    k = int(np.argmin(d))
    return float(cum[k] + t[k] * L[k]), float(d[k]), cum


def _at(path: np.ndarray, cum: np.ndarray, s: float) -> tuple[np.ndarray, float]:
    """Point at arc length ``s`` and the heading (rad from north toward east) of its segment."""
    s = min(max(s, 0.0), float(cum[-1]))
    k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(path) - 2)
    seg = path[k + 1] - path[k]
    L = max(float(np.hypot(*seg)), 1e-12)
    return path[k] + (s - cum[k]) / L * seg, math.atan2(seg[1], seg[0])


@ALGOS.register("quad_expert", schema=QuadExpertConfig, trainer="evaluate")
class QuadExpert(CorePolicy):
    """The map expert on a ``quad_waypoint`` or ``quad_obstacle`` core (``attach_core``)."""

    config_cls = QuadExpertConfig

    def attach_core(self, core) -> None:
        if getattr(core, "task", None) not in ("quad_waypoint", "quad_obstacle"):
            raise ValueError(f"algo=quad_expert flies the quadrotor tasks, got task core {type(core).__name__} "
                             f"(fix: task=quad_waypoint or task=quad_obstacle)")
        gap = float(core.scene_config.min_gap)
        if gap < 2 * self.cfg.inflation:
            raise ValueError(f"quad_expert: the scene's min_gap={gap:g} m is narrower than the expert's corridor "
                             f"2 x inflation = {2 * self.cfg.inflation:g} m (fix: sim.scene.min_gap >= "
                             f"{2 * self.cfg.inflation:g} or algo.inflation <= {gap / 2:g})")
        self.core = core
        self._plans: dict[int, tuple] = {}
        self._paths: list = [None] * core.n
        self._seen = np.full(core.n, -1, np.int64)

    def _plan(self, i: int) -> ScenePlan:
        """The plan of env i's present scene (cached by scene seed; a hand-built scene of the same seed
        is another scene)."""
        core = self.core
        scene = core.sims[i].scene
        key = int(core.scene_seeds[i])
        if key not in self._plans or self._plans[key][0] is not scene:
            if len(self._plans) > 4 * core.n:
                self._plans.clear()
            self._plans[key] = (scene, ScenePlan(scene, self.cfg))
        return self._plans[key][1]

    def waypoints(self) -> np.ndarray:
        """(n, 7) labels: the path point ``lookahead`` ahead in the yaw frame (forward, right, down, m) and
        the path heading there relative to the present yaw as a quaternion (x, y, z, w)."""
        core, cfg = self.core, self.cfg
        if core is None:
            raise ValueError("quad_expert: no task core to plan on (fix: attach_core(core) first)")
        yaw = core.yaw
        out = np.zeros((core.n, 7))
        for i in range(core.n):
            p = core.pos[i, :2]
            if self._seen[i] != core.resets[i] or self._paths[i] is None:
                self._paths[i] = self._plan(i).path(*p)
                self._seen[i] = core.resets[i]
            s, d, cum = _project(self._paths[i], p)
            if d > cfg.replan_distance:
                self._paths[i] = self._plan(i).path(*p)
                s, d, cum = _project(self._paths[i], p)
            target, heading = _at(self._paths[i], cum, s + cfg.lookahead)
            dn, de = target - p
            c, s_ = math.cos(yaw[i]), math.sin(yaw[i])
            fwd, right = c * dn + s_ * de, -s_ * dn + c * de
            down = -core.s.altitude - core.pos[i, 2]
            vec = np.array([fwd, right, down])
            norm = float(np.linalg.norm(vec))
            limit = getattr(core.s, "max_waypoint", math.inf)
            if norm > limit:                     # never an action the task refuses
                vec *= limit / norm
            rel = (heading - yaw[i] + math.pi) % (2 * math.pi) - math.pi
            out[i] = [*vec, 0.0, 0.0, math.sin(rel / 2), math.cos(rel / 2)]
        return out

    def velocity_actions(self, wp: np.ndarray) -> np.ndarray:
        """``quad_obstacle`` actions in [-1, 1]^3 that fly toward the label points ``wp`` (n, 7)."""
        core, cfg, s = self.core, self.cfg, self.core.s
        err = np.arctan2(wp[:, 1], wp[:, 0])                     # heading error to the label point
        v = cfg.speed * np.clip(np.cos(err), 0.0, 1.0)
        v = np.minimum(v, s.max_forward)
        rate = np.where(np.abs(err) < math.pi / 2, 2.0 * cfg.speed * np.sin(err) / cfg.lookahead,
                        np.sign(err) * s.max_yaw_rate)
        down = cfg.altitude_gain * (-s.altitude - core.pos[:, 2])
        a = np.stack([2.0 * v / s.max_forward - 1.0, down / s.max_vertical, rate / s.max_yaw_rate], 1)
        return np.clip(a, -1.0, 1.0)

    def act_greedy(self, obs):
        wp = self.waypoints()
        a = wp if self.core.waypoint_mode else self.velocity_actions(wp)
        return torch.as_tensor(a, dtype=torch.float32), None
