"""``algo=quad_depth_planner``: a waypoint planner on the depth image (issue 16 §6), the row between
the map expert (which knows the scene) and WPNet (which learns from the expert's labels).

Every policy step it sees what WPNet sees, the observation's ``depth`` (the simulator's with
``perception=none``, the depth net's prediction with a depth model in the observation path) and the
``state`` (roll, pitch, altitude, goal bearing), and nothing of the scene:

1. **Back-projection.** Each pixel's planar depth times its camera ray (``Camera.rays``) is a point
   in the optical frame; the camera mount and the drone's roll, pitch and altitude take it to the yaw
   frame (forward, right, up from the drone's ground point). Pixels at the far plane (nothing hit)
   and points outside the flight band (``band`` m above and below the drone: the ground, tree tops)
   are dropped.
2. **Candidate fan.** ``candidates`` headings evenly over +-``fan_deg`` about the present heading
   (inside the camera's field of view). A heading's corridor is the strip ``radius`` m to each side
   of its ray; its free length is the distance along the ray to the first point inside the strip
   (``inf`` if none).
3. **Choice.** Of the headings free for at least ``check_distance`` m, the one closest to the goal
   bearing (the north line: straight north); if none is, the one with the longest free length.
4. **Waypoint.** ``lookahead`` m along the chosen heading (shortened to the free length less
   ``radius`` when that is less), the altitude error as its down component, and the chosen heading
   as the relative-yaw quaternion: the drone turns to look where it goes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from uwrl.algos.core_policy import CorePolicy, require_waypoint_core
from uwrl.checks import require
from uwrl.registry import ALGOS
from uwrl.sim.frames import euler_to_quat

__all__ = ["DepthPlannerConfig", "DepthPlanner", "free_lengths"]


@dataclass
class DepthPlannerConfig:
    """Waypoint planner on the depth image (uwrl.algos.depth_planner)."""
    lookahead: float = 1.5          # m, waypoint length: 1 s at 1.5 m/s, as the expert's label (issue 16 §4)
    check_distance: float = 3.0     # m a heading must be free for to count as free (2 s at 1.5 m/s)
    radius: float = 0.4             # m, half the corridor: the cf2x's 0.06 m cylinder + 0.34 m margin
    fan_deg: float = 40.0           # half-width of the candidate fan (the camera's hfov is 90 deg)
    candidates: int = 17            # headings in the fan (5 deg apart at the defaults)
    band: float = 0.5               # m above and below the drone in which a point is an obstacle
    depth_key: str = "depth"        # the observation key of the depth it reads

    def __post_init__(self) -> None:
        require(self.lookahead > 0 and self.check_distance > 0 and self.radius > 0 and self.band > 0,
                "algo: lookahead, check_distance, radius and band must be > 0 m (fix: e.g. the defaults)")
        require(0 < self.fan_deg < 90, f"algo.fan_deg must be in (0, 90) degrees (got {self.fan_deg})")
        require(self.candidates >= 2, f"algo.candidates must be >= 2 (got {self.candidates})")


def free_lengths(fwd: np.ndarray, right: np.ndarray, headings: np.ndarray, radius: float) -> np.ndarray:
    """(K,) distance along each heading (rad, + = right of forward) to the first of the points (fwd,
    right) (m, yaw frame) within ``radius`` of its ray, inf where none is."""
    c, s = np.cos(headings)[:, None], np.sin(headings)[:, None]
    along = c * fwd[None] + s * right[None]
    across = np.abs(-s * fwd[None] + c * right[None])
    hit = (across < radius) & (along > 0.0)
    return np.where(hit, along, np.inf).min(1, initial=np.inf)


@ALGOS.register("quad_depth_planner", schema=DepthPlannerConfig, trainer="evaluate")
class DepthPlanner(CorePolicy):
    """The fan planner as a ``quad_waypoint`` policy (``act_greedy``); the camera from its core."""

    config_cls = DepthPlannerConfig

    def attach_core(self, core) -> None:
        require_waypoint_core(core, "quad_depth_planner")
        cam = core.sims[0].camera
        space = core.observation_space.spaces.get(self.cfg.depth_key)
        if space is None or tuple(space.shape[1:]) != (cam.height, cam.width):
            raise ValueError(f"algo=quad_depth_planner reads '{self.cfg.depth_key}' at the camera's "
                             f"{cam.height}x{cam.width}, the observation gives "
                             f"{None if space is None else tuple(space.shape)} (fix: algo.depth_key=depth)")
        half = math.degrees(math.atan(0.5 * cam.width / cam.fx))
        if self.cfg.fan_deg > half:
            raise ValueError(f"algo.fan_deg={self.cfg.fan_deg:g} reaches outside the camera's field of view "
                             f"(+-{half:.1f} deg) (fix: algo.fan_deg <= {half:.1f})")
        self.core, self.camera = core, cam
        self.far = float(cam.far)
        self.altitude = float(core.s.altitude)
        self.max_waypoint = float(getattr(core.s, "max_waypoint", math.inf))
        self.headings = np.radians(np.linspace(-self.cfg.fan_deg, self.cfg.fan_deg, self.cfg.candidates))

    def points(self, depth: np.ndarray, roll: float, pitch: float, altitude: float) -> tuple[np.ndarray, np.ndarray]:
        """(fwd, right) m in the yaw frame of the depth image's points inside the flight band."""
        cam = self.camera
        hit = (depth > 0.0) & (depth < 0.999 * self.far) & np.isfinite(depth)
        p_cam, R = cam.pose(np.array([0.0, 0.0, -altitude]), euler_to_quat(np.array([roll, pitch, 0.0])))
        pts = (depth[hit][:, None] * cam.rays[hit]) @ R.T + p_cam          # NED about the drone's ground point
        up = -pts[:, 2]
        keep = np.abs(up - altitude) < self.cfg.band
        return pts[keep, 0], pts[keep, 1]

    def waypoints(self, obs) -> np.ndarray:
        cfg = self.cfg
        depth = np.asarray(obs[cfg.depth_key], np.float64)[:, 0]
        state = np.asarray(obs["state"], np.float64)
        out = np.zeros((depth.shape[0], 7))
        for i in range(depth.shape[0]):
            roll, pitch, altitude, goal = state[i, 3], state[i, 4], state[i, 6], state[i, 7]
            free = free_lengths(*self.points(depth[i], roll, pitch, altitude), self.headings, cfg.radius)
            ok = free >= cfg.check_distance
            k = int(np.argmin(np.where(ok, np.abs(self.headings - goal), np.inf))) if ok.any() else int(np.argmax(free))
            length = min(cfg.lookahead, max(float(free[k]) - cfg.radius, 0.0))
            h = float(self.headings[k])
            vec = np.array([length * math.cos(h), length * math.sin(h), altitude - self.altitude])
            norm = float(np.linalg.norm(vec))
            if norm > self.max_waypoint:
                vec *= self.max_waypoint / norm
            out[i] = [*vec, 0.0, 0.0, math.sin(h / 2), math.cos(h / 2)]
        return out

    def act_greedy(self, obs):
        return torch.as_tensor(self.waypoints(obs), dtype=torch.float32), None
