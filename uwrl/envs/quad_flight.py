"""Quadrotor flight tasks over ``sim=quadrotor`` (issue 16 §3): cross a forest (or a corridor) from its
south edge to its north line without touching anything.

Core :class:`QuadFlightBatch`: one :class:`~uwrl.sim.quadrotor.QuadrotorSim` (its own PyBullet client,
scene, body and camera) per env, stepped in a Python loop, and one batched
:class:`~uwrl.control.quadrotor.QuadrotorController` for all of them. One sim per env rather than the
batched NumPy model teleporting one PyBullet body per env: PyBullet then integrates the body itself, so
contacts are seen (and resolved) at every 240 Hz physics step rather than sampled at the control rate,
the sim is used exactly as its tests check it, and the cost is small beside the camera (one drone's
plain-float physics step is ~0.1 ms, one 128x96 render of the forest ~15 ms).

Two tasks, one core (``task.name``):

``quad_waypoint`` (seed 003, ``uwrl/QuadWaypoint-v0``)
    Action ``Box(7)`` = a waypoint (forward, right, down) in metres in the yaw frame (the heading's
    frame, level), its norm <= ``max_waypoint`` (3 m), and a unit quaternion (x, y, z, w) whose yaw is
    the heading at the waypoint relative to the present one (its roll and pitch are ignored: a
    quadrotor cannot hold them). The waypoint is held for one policy period (``policy_hz`` 4: 0.25 s)
    as the position controller's carrot, the speed capped at ``speed_max`` (1.5 m/s). A quaternion is
    normalised (any non-zero one names a rotation); NaN/Inf, a waypoint beyond 3 m or a zero
    quaternion is a one-line error: nothing is clipped. Observation ``Dict``: ``rgb`` uint8 (3, H, W),
    ``depth`` float32 (1, H, W) ground-truth planar depth (m, ``far`` where nothing is hit) at the
    sim camera's size, and ``state`` float32 (8,) = velocity in the yaw frame (forward, right, down,
    m/s), roll, pitch (rad), yaw rate (body r, rad/s), altitude (m), goal bearing (rad).

``quad_obstacle`` (``uwrl/QuadObstacle-v0``, like Aerial Gym's navigation task)
    Action ``Box([-1, 1]^3)`` at ``policy_hz`` 12 = forward speed ``(a0 + 1) / 2 * max_forward``
    (0..2 m/s, along the heading, level), vertical speed ``a1 * max_vertical`` (+-0.5 m/s, NED: +
    descends) and yaw rate ``a2 * max_yaw_rate`` (+-1.5 rad/s, + turns right), through the velocity
    controller. Out of bounds or NaN is a one-line error. Observation ``Dict``: ``depth`` float32
    (1, 48, 64) (``image_size``; the sim camera's depth min-pooled by an integer factor, so a thin
    trunk never vanishes) and ``state`` float32 (6,) = goal bearing (rad), altitude error (altitude -
    ``altitude``, m), velocity in the yaw frame (3, m/s), yaw rate (rad/s).

Both (design, issue 16 §3): the drone starts at rest at ``altitude`` (1.5 m) on the south edge
(north 0), east uniform in +-``start_east`` (5 m), heading uniform in +-``start_yaw_deg`` (30 deg) from
north, both drawn from the episode's scene seed (every policy meets the same starts). Reward: metres
made good north in the step; a collision (any contact of the body with the scene, the ground
included) gives ``collision_penalty`` (-10) instead and ends the episode; leaving the field (east
beyond +-width/2, ``escape_behind`` m south of the start line, or above ``max_altitude``) gives
``escape_penalty`` and ends it; crossing the north line (the scene's ``length``) is a success and ends
it; ``time_limit`` (40 s) truncates. Contacts are checked after every control step (48 Hz), and the
physics of the rest of a policy period is skipped after one.

``info`` per env: ``success``, ``collision``, ``escape`` (bool); ``distance_made_good`` (north from the
start, m); ``collision_free_distance`` (path flown, 3-D, before the first contact, m: the whole path
of an episode without one; [S L139]); ``mean_speed`` (path / time, m/s); ``min_clearance`` (smallest
horizontal gap between the body's collision cylinder and an obstacle footprint so far, m: <= 0 means
touching); ``pose``.

Scene seeds: as ``underwater_obstacle`` (``scene_seed``): a core seeded inside a split plays that
split's scenes only, and the same seed replays the same scenes, starts and, for the same actions,
trajectories.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from uwrl.control.quadrotor import QuadGains, QuadrotorController
from uwrl.envs.underwater_obstacle import _split_of, scene_seed
from uwrl.envs.sims import per_env_sims
from uwrl.registry import TASKS
from uwrl.sim.frames import quat_to_euler, quat_to_rotmat
from uwrl.sim.quadrotor import QuadrotorConfig, QuadrotorSim, QuadState, make_quadrotor

__all__ = ["QuadFlightSettings", "QuadWaypointSettings", "QuadObstacleSettings", "QuadFlightBatch",
           "QuadWaypointEnv", "QuadObstacleEnv", "make_quad_waypoint", "make_quad_obstacle", "WAYPOINT_STATE",
           "OBSTACLE_STATE"]

#: names of the ``state`` observation's entries (units in the module docstring)
WAYPOINT_STATE = ("v_forward", "v_right", "v_down", "roll", "pitch", "yaw_rate", "altitude", "goal_bearing")
OBSTACLE_STATE = ("goal_bearing", "altitude_error", "v_forward", "v_right", "v_down", "yaw_rate")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclass
class QuadFlightSettings:
    """What both quadrotor tasks share (SI units, NED); the experiment files fix every one."""

    policy_hz: float = 4.0                # Hz, one action per period; must divide the sim's control_hz
    time_limit: float = 40.0              # s, truncation (issue 16 §3)
    altitude: float = 1.5                 # m, start altitude and the obstacle task's reference (issue 16 §4)
    start_east: float = 5.0               # m, start east drawn uniformly in +-start_east (issue 16 §3)
    start_yaw_deg: float = 30.0           # deg, start heading drawn uniformly in +-start_yaw_deg from north
    max_altitude: float = 3.0             # m, above it the episode ends as an escape (no flying over the trees)
    escape_behind: float = 2.0            # m south of the start line that ends the episode as an escape
    collision_penalty: float = -10.0      # reward of a colliding step (issue 16 §3); the episode ends
    escape_penalty: float = -10.0         # reward of the step that leaves the field; the episode ends
    controller: QuadGains = field(default_factory=QuadGains)

    def __post_init__(self) -> None:
        name = getattr(self, "_task", "quad")
        self.controller = QuadGains.from_mapping(self.controller)
        for key in ("policy_hz", "time_limit", "altitude", "max_altitude", "escape_behind"):
            v = getattr(self, key)
            if not (_finite(v) and v > 0):
                raise ValueError(f"{name}: {key} must be a finite number > 0 (got {v!r}) "
                                 f"(fix: e.g. {key}={getattr(type(self), key)})")
        for key in ("start_east", "start_yaw_deg"):
            v = getattr(self, key)
            if not (_finite(v) and v >= 0):
                raise ValueError(f"{name}: {key} must be a finite number >= 0 (got {v!r}) (fix: e.g. {key}=0)")
        if self.start_yaw_deg >= 90:
            raise ValueError(f"{name}: start_yaw_deg={self.start_yaw_deg} would start heading away from the goal "
                             f"(fix: < 90, e.g. 30)")
        if self.altitude >= self.max_altitude:
            raise ValueError(f"{name}: altitude={self.altitude} m is not below max_altitude={self.max_altitude} m "
                             f"(fix: a flight altitude inside the band, e.g. 1.5)")
        for key in ("collision_penalty", "escape_penalty"):
            v = getattr(self, key)
            if not (_finite(v) and v <= 0):
                raise ValueError(f"{name}: {key} must be a finite number <= 0 (got {v!r}) (fix: e.g. {key}=-10.0)")


@dataclass
class QuadWaypointSettings(QuadFlightSettings):
    """``task=quad_waypoint`` (seed 003): waypoint + quaternion held as a position carrot."""

    _task = "quad_waypoint"
    policy_hz: float = 4.0                # Hz: each waypoint held 0.25 s (issue 16 §3)
    max_waypoint: float = 3.0             # m, largest waypoint distance (issue 16 §3)
    speed_max: float = 1.5                # m/s, the position loop's speed cap (issue 16 §3)

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("max_waypoint", "speed_max"):
            v = getattr(self, key)
            if not (_finite(v) and v > 0):
                raise ValueError(f"quad_waypoint: {key} must be a finite number > 0 (got {v!r}) "
                                 f"(fix: e.g. {key}={getattr(QuadWaypointSettings, key)})")


@dataclass
class QuadObstacleSettings(QuadFlightSettings):
    """``task=quad_obstacle``: forward speed, vertical speed and yaw rate on a depth image."""

    _task = "quad_obstacle"
    policy_hz: float = 12.0               # Hz (issue 16 §3)
    max_forward: float = 2.0              # m/s at a0 = +1 (0 at a0 = -1)
    max_vertical: float = 0.5             # m/s at a1 = +-1 (NED: + descends)
    max_yaw_rate: float = 1.5             # rad/s at a2 = +-1 (+ turns right)
    image_size: list[int] = field(default_factory=lambda: [64, 48])   # [width, height] px of the depth
    observation: str = "depth"            # depth | both (+ the camera's RGB: a depth net in the loop reads it)

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("max_forward", "max_vertical", "max_yaw_rate"):
            v = getattr(self, key)
            if not (_finite(v) and v > 0):
                raise ValueError(f"quad_obstacle: {key} must be a finite number > 0 (got {v!r}) "
                                 f"(fix: e.g. {key}={getattr(QuadObstacleSettings, key)})")
        try:
            size = [int(x) for x in self.image_size]
            ok = len(size) == 2 and size == list(self.image_size) and min(size) >= 1
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"quad_obstacle: image_size must be [width, height] positive integers "
                             f"(got {self.image_size!r}) (fix: e.g. image_size=[64, 48])")
        self.image_size = size
        if self.observation not in ("depth", "both"):
            raise ValueError(f"quad_obstacle: observation must be depth or both (got {self.observation!r}) "
                             f"(fix: task.observation=both to add the camera's RGB)")


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


class QuadFlightBatch:
    """``n`` quadrotor flight episodes, one :class:`QuadrotorSim` each (the task core of both tasks).

    ``sim``: a :class:`QuadrotorSim` (used as env 0; the others are built from its config), a
    :class:`QuadrotorConfig` or mapping, or None (defaults).
    """

    camera_topic = "/quad/camera"
    # per-episode quantities the evaluation reports as the mean of their final values
    final_values = ("distance_made_good", "collision_free_distance", "mean_speed", "min_clearance")
    pose_size = 7   # position NED (3), quaternion body FRD -> NED xyzw (4)

    def __init__(self, task: str, num_envs: int, settings: QuadFlightSettings | None = None, sim=None, seed: int = 0):
        if task not in ("quad_waypoint", "quad_obstacle"):
            raise ValueError(f"quad task: unknown task '{task}' (fix: quad_waypoint or quad_obstacle)")
        self.task = task
        self.waypoint_mode = task == "quad_waypoint"
        self.n = int(num_envs)
        if self.n < 1:
            raise ValueError(f"{task}: num_envs must be >= 1 (got {num_envs}) (fix: num_envs=1 or more)")
        _split_of(int(seed))
        want = QuadWaypointSettings if self.waypoint_mode else QuadObstacleSettings
        self.s = s = settings if settings is not None else want()
        if not isinstance(s, want):
            raise ValueError(f"{task}: settings of type {type(s).__name__}, expected {want.__name__} (fix: build it from "
                             f"{want.__name__})")
        given = per_env_sims(sim, self.n, QuadrotorSim, f"{task}: ")
        if given is not None:
            first, cfg = given[0], given[0].cfg
        elif isinstance(sim, QuadrotorSim):
            first, cfg = sim, sim.cfg
        elif sim is None or isinstance(sim, (QuadrotorConfig, Mapping)):
            first, cfg = None, QuadrotorConfig.from_mapping(sim)
        else:
            raise ValueError(f"task={task} runs on sim=quadrotor, got {type(sim).__name__} (fix: sim=quadrotor)")
        ratio = cfg.control_hz / s.policy_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"{task}: policy_hz={s.policy_hz:g} does not divide the sim's control_hz={cfg.control_hz:g} "
                             f"(fix: task.policy_hz= a divisor, e.g. {cfg.control_hz / max(1, round(ratio)):g})")
        self.control_steps = int(round(ratio))
        self.sims = given or [first if first is not None else QuadrotorSim(cfg)] + [QuadrotorSim(cfg) for _ in range(self.n - 1)]
        self.cfg = cfg
        sim0 = self.sims[0]
        self.airframe = sim0.airframe
        self.scene_config = sc = sim0.scene_config
        self.camera = sim0.camera
        self.control_dt = sim0.control_dt
        self.control_period = self.control_steps * self.control_dt     # the policy period, s
        self.max_steps = max(1, int(round(s.time_limit * s.policy_hz)))
        self.goal_north = float(sc.length)
        self.half_width = 0.5 * float(sc.width)
        if s.start_east >= self.half_width:
            raise ValueError(f"{task}: start_east={s.start_east} m reaches the field's edge at {self.half_width:g} m "
                             f"(fix: start_east < {self.half_width:g})")
        ceiling = sc.height if sc.kind == "indoor" else sc.trunk_height
        if s.max_altitude > ceiling:
            raise ValueError(f"{task}: max_altitude={s.max_altitude} m is above the {sc.kind}'s "
                             f"{'ceiling' if sc.kind == 'indoor' else 'trunk tops'} at {ceiling:g} m: the drone "
                             f"could fly over the obstacles (fix: max_altitude <= {ceiling:g})")
        self.controller = QuadrotorController(self.airframe, self.n, dt=self.control_dt, gains=s.controller)
        H, W = self.camera.height, self.camera.width
        far = np.float32(self.camera.far)
        inf = np.float32(np.inf)
        if self.waypoint_mode:
            self.image_size = (W, H)
            self.observation_space = gym.spaces.Dict({
                "rgb": gym.spaces.Box(0, 255, (3, H, W), np.uint8),
                "depth": gym.spaces.Box(np.float32(0.0), far, (1, H, W), np.float32),
                "state": gym.spaces.Box(-inf, inf, (len(WAYPOINT_STATE),), np.float32)})
            lim = np.float32(s.max_waypoint)
            self.action_space = gym.spaces.Box(np.array([-lim] * 3 + [-1.0] * 4, np.float32),
                                               np.array([lim] * 3 + [1.0] * 4, np.float32), dtype=np.float32)
        else:
            w, h = s.image_size
            if W % w or H % h:
                raise ValueError(f"quad_obstacle: image_size {w}x{h} is not the sim camera's {W}x{H} divided by an "
                                 f"integer (fix: sim.camera.width/height = a multiple, e.g. {2 * w}x{2 * h})")
            self.image_size = (w, h)
            self._pool = (H // h, W // w)
            if s.observation == "both" and getattr(cfg, "renderer", "pybullet") != "pybullet":
                raise ValueError(f"quad_obstacle: task.observation=both needs the camera's RGB, and sim.renderer="
                                 f"{cfg.renderer} renders depth only (fix: sim.renderer=pybullet)")
            self.observation_space = gym.spaces.Dict({
                **({"rgb": gym.spaces.Box(0, 255, (3, H, W), np.uint8)} if s.observation == "both" else {}),
                "depth": gym.spaces.Box(np.float32(0.0), far, (1, h, w), np.float32),
                "state": gym.spaces.Box(-inf, inf, (len(OBSTACLE_STATE),), np.float32)})
            self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        n = self.n
        self._rgb = np.zeros((n, 3, H, W), np.uint8)
        self._depth_full = np.zeros((n, H, W), np.float32)
        self._depth = np.zeros((n, 1, *self.image_size[::-1]), np.float32)
        self.pos = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))
        self.quat = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        self.rates = np.zeros((n, 3))
        self.start = np.zeros((n, 3))
        self.start_yaw = np.zeros(n)
        self.steps = np.zeros(n, np.int64)
        self.episode = np.zeros(n, np.int64)
        self.resets = np.zeros(n, np.int64)        # per env: how often it was reset (an expert re-plans on a change)
        self.scene_seeds = np.full(n, -1, np.int64)
        self.path_length = np.zeros(n)
        self.free_distance = np.zeros(n)
        self.min_clearance = np.full(n, np.inf)
        self.collided = np.zeros(n, bool)
        self._circles = np.zeros((n, 0, 3))
        self._rects = np.zeros((n, 0, 5))
        self._ready = np.zeros(n, bool)
        self.seed(seed)

    # -- seeding --------------------------------------------------------------------------------
    def seed(self, seed: int) -> None:
        """Scene seeds restart from ``seed`` (which must lie in a split); episode counters reset."""
        seed = int(seed)
        _split_of(seed)
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self.episode[:] = 0

    # -- state ----------------------------------------------------------------------------------
    @property
    def yaw(self) -> np.ndarray:
        return quat_to_euler(self.quat)[:, 2]

    def _read(self, i: int) -> None:
        st = self.sims[i].state()
        self.pos[i], self.vel[i], self.quat[i], self.rates[i] = st.position[0], st.velocity[0], st.quat[0], st.rates[0]

    def _state(self) -> QuadState:
        return QuadState(self.pos, self.vel, self.quat, self.rates)

    def _footprints(self) -> None:
        """Per env, padded: circles (north, east, r) and rectangles (north, east, half x, half y, yaw) of
        the obstacles in the flight band (for the clearance)."""
        circ, rect = [], []
        for sim in self.sims:
            fp = sim.scene.footprints()
            circ.append(fp["circles"])
            rect.append(np.array([[*sim.scene[j].position[:2], 0.5 * sim.scene[j].size[0], 0.5 * sim.scene[j].size[1],
                                   sim.scene[j].yaw] for j in fp["rectangle_index"]]).reshape(-1, 5))
        far = 1e6
        kc, kr = max(len(c) for c in circ), max(len(r) for r in rect)
        self._circles = np.tile([far, far, 0.0], (self.n, kc, 1))
        self._rects = np.tile([far, far, 0.0, 0.0, 0.0], (self.n, kr, 1))
        for i, (c, r) in enumerate(zip(circ, rect)):
            self._circles[i, :len(c)] = c
            self._rects[i, :len(r)] = r

    def clearance(self, pos: np.ndarray | None = None) -> np.ndarray:
        """(n,) horizontal gap (m) between each body's collision cylinder and the nearest footprint."""
        p = self.pos if pos is None else pos
        best = np.full(self.n, np.inf)
        c = self._circles
        if c.shape[1]:
            d = np.hypot(c[..., 0] - p[:, None, 0], c[..., 1] - p[:, None, 1]) - c[..., 2]
            best = np.minimum(best, d.min(1))
        r = self._rects
        if r.shape[1]:
            dn, de = p[:, None, 0] - r[..., 0], p[:, None, 1] - r[..., 1]
            cy, sy = np.cos(r[..., 4]), np.sin(r[..., 4])
            x, y = cy * dn + sy * de, -sy * dn + cy * de
            d = np.hypot(np.maximum(np.abs(x) - r[..., 2], 0.0), np.maximum(np.abs(y) - r[..., 3], 0.0))
            best = np.minimum(best, d.min(1))
        return best - self.airframe.collision_radius

    def _render(self, i: int) -> None:
        sim = self.sims[i]
        if self.waypoint_mode:
            sim.observe(self._rgb[i], self._depth[i, 0])
            return
        sim.observe(self._rgb[i] if self.s.observation == "both" else None, self._depth_full[i])
        ph, pw = self._pool
        h, w = self.image_size[1], self.image_size[0]
        self._depth[i, 0] = self._depth_full[i].reshape(h, ph, w, pw).min(axis=(1, 3))

    def _obs(self) -> dict[str, np.ndarray]:
        yaw = self.yaw
        c, s_ = np.cos(yaw), np.sin(yaw)
        v = np.stack([c * self.vel[:, 0] + s_ * self.vel[:, 1], -s_ * self.vel[:, 0] + c * self.vel[:, 1],
                      self.vel[:, 2]], 1)
        altitude = -self.pos[:, 2]
        bearing = _wrap(-yaw)          # the goal is the north line: north, seen from the heading (+ = right)
        if self.waypoint_mode:
            eul = quat_to_euler(self.quat)
            state = np.column_stack([v, eul[:, 0], eul[:, 1], self.rates[:, 2], altitude, bearing])
            return {"rgb": self._rgb.copy(), "depth": self._depth.copy(), "state": state.astype(np.float32)}
        state = np.column_stack([bearing, altitude - self.s.altitude, v, self.rates[:, 2]])
        rgb = {"rgb": self._rgb.copy()} if self.s.observation == "both" else {}
        return {**rgb, "depth": self._depth.copy(), "state": state.astype(np.float32)}

    @property
    def action_parts(self) -> dict[str, slice] | None:
        """The waypoint action's parts, scored apart against a reference (uwrl.train.evaluate)."""
        return {"xyz": slice(0, 3), "quaternion": slice(3, 7)} if self.waypoint_mode else None

    def draw_actions(self, i: int, frame: np.ndarray, action, reference=None) -> np.ndarray | None:
        """Env i's camera frame (H, W, 3) uint8 with the waypoint of ``action`` drawn as a red x and the
        reference's (e.g. the map expert's) as a green o where they lie in front of the camera; None in
        the obstacle task (velocity commands have no point to draw)."""
        if not self.waypoint_mode:
            return None
        import cv2

        img = np.ascontiguousarray(frame, np.uint8).copy()
        cam = self.sims[i].camera
        p_cam, R = cam.pose(self.pos[i], self.quat[i])
        c, s_ = math.cos(self.yaw[i]), math.sin(self.yaw[i])
        size = max(4, img.shape[1] // 16)
        for a, colour, marker in ((action, (255, 0, 0), cv2.MARKER_TILTED_CROSS), (reference, (0, 255, 0), None)):
            if a is None:
                continue
            f, r, d = (float(v) for v in np.asarray(a)[:3])
            x = R.T @ (self.pos[i] + np.array([c * f - s_ * r, s_ * f + c * r, d]) - p_cam)   # optical frame
            if x[2] <= cam.near:
                continue
            u, v = cam.K[0, 0] * x[0] / x[2] + cam.K[0, 2], cam.K[1, 1] * x[1] / x[2] + cam.K[1, 2]
            if not (0 <= u < img.shape[1] and 0 <= v < img.shape[0]):
                continue
            pt = (int(round(u)), int(round(v)))
            if marker is None:
                cv2.circle(img, pt, size // 2, colour, 1, cv2.LINE_AA)
            else:
                cv2.drawMarker(img, pt, colour, marker, size, 1, cv2.LINE_AA)
        return img

    @property
    def obs_key(self) -> str:
        """The observation key an image policy reads and the recorder draws."""
        return "rgb" if self.waypoint_mode else "depth"

    # -- API ------------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None, scene=None):
        """Reset all envs or those of a boolean mask: each gets its next scene seed (or ``scene``: one
        :class:`~uwrl.sim.quad_scenes.QuadScene` for all of them or a list with one per reset env) and
        its start drawn from that seed; at rest, hovering."""
        idx = np.arange(self.n) if mask is None else np.flatnonzero(np.asarray(mask).reshape(self.n))
        scenes = scene if isinstance(scene, (list, tuple)) else [scene] * idx.size
        if len(scenes) != idx.size:
            raise ValueError(f"{self.task}: reset got {len(scenes)} scenes for {idx.size} envs (fix: one scene per reset env)")
        s = self.s
        for i, sc in zip(idx, scenes):
            seed = scene_seed(self._seed, i, self.episode[i], self.n) if sc is None else int(sc.seed)
            if sc is None:
                self.episode[i] += 1
            draw = np.random.default_rng([seed, 3])                  # the start, per scene
            east = draw.uniform(-s.start_east, s.start_east)
            yaw = math.radians(draw.uniform(-s.start_yaw_deg, s.start_yaw_deg))
            kw = {"seed": seed} if sc is None else {"scene": sc}
            self.sims[i].reset(position=np.array([0.0, east, -s.altitude]), yaw=yaw, **kw)
            self.scene_seeds[i] = seed
            self.resets[i] += 1
            self._read(i)
            self.start[i] = self.pos[i]
            self.start_yaw[i] = yaw
            self._render(i)
        if idx.size:
            self._footprints()
            m = np.isin(np.arange(self.n), idx)
            self.controller.reset(m)
            self.steps[idx] = 0
            self.path_length[idx] = 0.0
            self.free_distance[idx] = 0.0
            self.collided[idx] = False
            self.min_clearance[idx] = self.clearance()[idx]
            self._ready[idx] = True
        return self._obs()

    def _waypoint_targets(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Validated waypoint action -> (world target (n, 3) m NED, heading (n,) rad)."""
        a = np.asarray(action)
        if a.size != self.n * 7:
            raise ValueError(f"quad_waypoint: action has shape {a.shape}, expected ({self.n}, 7) "
                             f"(fix: waypoint xyz (m, yaw frame) + quaternion xyzw per env)")
        try:
            a = a.astype(np.float64).reshape(self.n, 7)
        except (TypeError, ValueError):
            raise ValueError(f"quad_waypoint: action of dtype {a.dtype} is not numeric (fix: floats)") from None
        bad = ~np.isfinite(a).all(1)
        if bad.any():
            raise ValueError(f"quad_waypoint: action contains NaN/Inf in env rows {np.flatnonzero(bad)[:8].tolist()} "
                             f"(fix: check the policy output; nothing is clipped)")
        dist = np.linalg.norm(a[:, :3], axis=1)
        far = dist > self.s.max_waypoint + 1e-6
        if far.any():
            raise ValueError(f"quad_waypoint: waypoint {dist[far].max():.3g} m away in env rows "
                             f"{np.flatnonzero(far)[:8].tolist()} exceeds max_waypoint={self.s.max_waypoint:g} m "
                             f"(fix: scale the policy's waypoints to <= {self.s.max_waypoint:g} m; nothing is clipped)")
        qn = np.linalg.norm(a[:, 3:], axis=1)
        zero = qn < 1e-6
        if zero.any():
            raise ValueError(f"quad_waypoint: zero quaternion in env rows {np.flatnonzero(zero)[:8].tolist()} "
                             f"(fix: a unit quaternion xyzw, e.g. [0, 0, 0, 1] for the present heading)")
        yaw = self.yaw
        c, s_ = np.cos(yaw), np.sin(yaw)
        f, r, d = a[:, 0], a[:, 1], a[:, 2]
        target = self.pos + np.stack([c * f - s_ * r, s_ * f + c * r, d], 1)
        rel = quat_to_euler(a[:, 3:] / qn[:, None])[:, 2]
        return target, _wrap(yaw + rel)

    def _velocity_commands(self, action) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validated obstacle action -> (forward m/s, down m/s, yaw rate rad/s)."""
        a = np.asarray(action)
        if a.size != self.n * 3:
            raise ValueError(f"quad_obstacle: action has shape {a.shape}, expected ({self.n}, 3) "
                             f"(fix: (forward, vertical, yaw rate) in [-1, 1] per env)")
        try:
            a = a.astype(np.float64).reshape(self.n, 3)
        except (TypeError, ValueError):
            raise ValueError(f"quad_obstacle: action of dtype {a.dtype} is not numeric (fix: floats in [-1, 1])") from None
        bad = ~np.isfinite(a).all(1)
        if bad.any():
            raise ValueError(f"quad_obstacle: action contains NaN/Inf in env rows {np.flatnonzero(bad)[:8].tolist()} "
                             f"(fix: check the policy output; nothing is clipped)")
        out = (np.abs(a) > 1.0 + 1e-6).any(1)
        if out.any():
            raise ValueError(f"quad_obstacle: action outside [-1, 1] in env rows {np.flatnonzero(out)[:8].tolist()} "
                             f"(max |a| = {np.abs(a).max():.4g}) (fix: squash or clip the policy output to the action space)")
        s = self.s
        return (a[:, 0] + 1.0) * 0.5 * s.max_forward, a[:, 1] * s.max_vertical, a[:, 2] * s.max_yaw_rate

    def step(self, action, active: np.ndarray | None = None):
        """``active`` (n,) bool, optional: only those envs advance (physics and camera); the others keep
        their state (an evaluator's finished episodes). Their outputs mean nothing."""
        if not self._ready.all():
            raise ValueError(f"{self.task}: step before reset in env rows {np.flatnonzero(~self._ready)[:8].tolist()} "
                             f"(fix: call reset() first)")
        s = self.s
        if self.waypoint_mode:
            target, heading = self._waypoint_targets(action)
        else:
            forward, down, yaw_rate = self._velocity_commands(action)
        run = np.ones(self.n, bool) if active is None else np.asarray(active, bool).reshape(self.n).copy()
        collision = np.zeros(self.n, bool)
        prev_north = self.pos[:, 0].copy()
        for _ in range(self.control_steps):
            st = self._state()
            if self.waypoint_mode:
                cmd = self.controller.position(st, target, yaw=heading, speed_max=s.speed_max)
            else:
                yaw = self.yaw
                v = np.stack([np.cos(yaw) * forward, np.sin(yaw) * forward, down], 1)
                cmd = self.controller.velocity(st, v, yaw_rate=yaw_rate)
            before = self.pos.copy()
            for i in np.flatnonzero(run):
                sim = self.sims[i]
                sim.step(cmd[i])
                self._read(i)
                if sim.collisions():
                    collision[i] = True
                    run[i] = False              # the rest of the period is not flown
            moved = np.linalg.norm(self.pos - before, axis=1)
            self.path_length += moved
            self.free_distance += np.where(self.collided, 0.0, moved)
            self.collided |= collision
            self.min_clearance = np.minimum(self.min_clearance, self.clearance())
        for i in range(self.n):
            if active is None or active[i]:
                self._render(i)
        self.steps += 1
        north, east, alt = self.pos[:, 0], self.pos[:, 1], -self.pos[:, 2]
        made_good = north - self.start[:, 0]
        escape = ((np.abs(east) > self.half_width) | (north < self.start[:, 0] - s.escape_behind)
                  | (alt > s.max_altitude)) & ~collision
        success = (north >= self.goal_north) & ~collision & ~escape
        reward = np.where(collision, s.collision_penalty, np.where(escape, s.escape_penalty, north - prev_north))
        terminated = collision | escape | success
        truncated = ~terminated & (self.steps >= self.max_steps)
        elapsed = np.maximum(self.steps * self.control_period, 1e-9)
        info = {"success": success, "collision": collision, "escape": escape,
                "distance_made_good": made_good.astype(np.float32),
                "collision_free_distance": self.free_distance.astype(np.float32),
                "mean_speed": (self.path_length / elapsed).astype(np.float32),
                "min_clearance": self.min_clearance.astype(np.float32), "pose": self.pose_vector()}
        return self._obs(), reward.astype(np.float32), terminated, truncated, info

    # -- recording ------------------------------------------------------------------------------
    def camera_frame(self, row):
        """The image to record from one env's observation: RGB (H, W, 3) uint8, or depth (H, W) m."""
        if isinstance(row, dict):
            row = row["rgb"] if "rgb" in row else row["depth"]
        row = np.asarray(row)
        return np.ascontiguousarray(row.transpose(1, 2, 0)) if row.shape[0] == 3 else row[0]

    def scene_boxes(self, i: int) -> dict[str, np.ndarray]:
        """Topic -> (K, 14) boxes of env i's scene: centre NED, quaternion xyzw, full size, colour rgba."""
        rows = []
        for o in self.sims[i].scene:
            h = o.yaw / 2
            rows.append([*o.position, 0.0, 0.0, math.sin(h), math.cos(h), *o.size, *o.color])
        return {"/quad/scene": np.array(rows, np.float64).reshape(-1, 14)}

    def pose_vector(self) -> np.ndarray:
        """(N, 7) float32: position NED (m), quaternion (x, y, z, w) body FRD -> NED."""
        return np.concatenate([self.pos, self.quat], 1).astype(np.float32)

    @staticmethod
    def pose_topics(pose: np.ndarray) -> dict[str, np.ndarray]:
        """Topic -> points (K, 3) world NED from one ``pose_vector`` row: the drone and a 0.3 m heading
        segment along body x."""
        p = np.asarray(pose, np.float64)
        ahead = p[:3] + 0.3 * quat_to_rotmat(p[3:7])[:, 0]
        return {"/quad/position": p[None, :3].astype(np.float32),
                "/quad/heading": np.stack([p[:3], ahead]).astype(np.float32)}

    def describe(self) -> dict:
        s, cfg = self.s, self.cfg
        out = {k: v for k, v in asdict(s).items()}
        out.update({
            "task": self.task, "max_steps": self.max_steps, "policy_period_s": self.control_period,
            "control_hz": cfg.control_hz, "physics_hz": cfg.physics_hz, "airframe": self.airframe.name,
            "camera": f"{self.camera.width}x{self.camera.height}, hfov {self.camera.cfg.hfov_deg:g} deg, "
                      f"far {self.camera.far:g} m",
            "image_size": list(self.image_size), "scene": asdict(self.scene_config),
            "goal": f"the north line {self.goal_north:g} m from the start line",
            "actions": (f"waypoint (forward, right, down) m in the yaw frame, |xyz| <= {s.max_waypoint:g}, + unit "
                        f"quaternion (relative yaw), held {self.control_period:g} s as a position carrot at "
                        f"<= {s.speed_max:g} m/s") if self.waypoint_mode
                       else (f"[-1, 1]^3 -> forward 0..{s.max_forward:g} m/s, vertical +-{s.max_vertical:g} m/s (NED), "
                             f"yaw rate +-{s.max_yaw_rate:g} rad/s, at {s.policy_hz:g} Hz"),
            "reward": f"metres made good north per step; {s.collision_penalty:g} and the end on collision",
            "collision_free_distance": "3-D path flown before the first contact (m)",
            "min_clearance": "smallest horizontal gap between the collision cylinder and an obstacle footprint (m)",
        })
        return out

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


class _QuadEnv(gym.Env):
    """A Gymnasium face over a core of one env; any settings field may be passed, and ``sim`` = a
    mapping of :class:`QuadrotorConfig` fields. ``reset(seed=s)`` restarts the scene sequence at split
    seed ``s``; ``options={"scene": QuadScene}`` plays a given scene."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    _task, _settings = "", QuadFlightSettings

    def __init__(self, render_mode: str | None = None, sim: Mapping[str, Any] | None = None, seed: int = 0, **settings):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"{self._task}: render_mode {render_mode!r} unsupported (fix: None or 'rgb_array')")
        build_task = make_quad_waypoint if self._task == "quad_waypoint" else make_quad_obstacle
        self.core = build_task(self._settings(**settings), make_quadrotor(dict(sim or {})), 1, seed)   # the registry's builders
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(self.core.s.policy_hz))}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        obs = self.core.reset(scene=(options or {}).get("scene"))
        return {k: v[0] for k, v in obs.items()}, {"scene_seed": int(self.core.scene_seeds[0])}

    def step(self, action):
        obs, r, term, trunc, info = self.core.step(np.asarray(action).reshape(1, -1))
        out = {k: (bool(v[0]) if v.dtype == bool else float(v[0])) for k, v in info.items() if k != "pose"}
        return {k: v[0] for k, v in obs.items()}, float(r[0]), bool(term[0]), bool(trunc[0]), out

    def render(self):
        return self.core.sims[0].render()["rgb"] if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        self.core.close()


class QuadWaypointEnv(_QuadEnv):
    """``uwrl/QuadWaypoint-v0``."""
    _task, _settings = "quad_waypoint", QuadWaypointSettings


class QuadObstacleEnv(_QuadEnv):
    """``uwrl/QuadObstacle-v0``."""
    _task, _settings = "quad_obstacle", QuadObstacleSettings


def _settings(cls, task_cfg):
    kw = {}
    for f in dataclasses.fields(cls):
        if hasattr(task_cfg, f.name):
            v = getattr(task_cfg, f.name)
            if f.name != "controller" and v is not None and not isinstance(v, (str, int, float, bool)):
                v = list(v)
            kw[f.name] = v
    return cls(**kw)


def _check_sim(task: str, sim) -> None:
    first = sim[0] if isinstance(sim, (list, tuple)) and sim else sim
    if not isinstance(first, (QuadrotorSim, QuadrotorConfig, Mapping)):
        what = "no sim" if first is None else type(first).__name__
        raise ValueError(f"task={task} runs on sim=quadrotor, got {what} (fix: sim=quadrotor)")


@TASKS.register("quad_waypoint", sim_per_env=True, schema=QuadWaypointSettings)
def make_quad_waypoint(task_cfg, sim, num_envs: int, seed: int, threads: int = 1) -> QuadFlightBatch:
    """``sim``: the ``num_envs`` :class:`QuadrotorSim` of ``sim=quadrotor`` (a list, one per env), or
    one (env 0). ``threads`` is unused."""
    _check_sim("quad_waypoint", sim)
    return QuadFlightBatch("quad_waypoint", num_envs, _settings(QuadWaypointSettings, task_cfg), sim=sim, seed=seed)


@TASKS.register("quad_obstacle", sim_per_env=True, schema=QuadObstacleSettings)
def make_quad_obstacle(task_cfg, sim, num_envs: int, seed: int, threads: int = 1) -> QuadFlightBatch:
    """``sim``: the ``num_envs`` :class:`QuadrotorSim` of ``sim=quadrotor`` (a list, one per env), or
    one (env 0). ``threads`` is unused."""
    _check_sim("quad_obstacle", sim)
    return QuadFlightBatch("quad_obstacle", num_envs, _settings(QuadObstacleSettings, task_cfg), sim=sim, seed=seed)
