"""AUV waypoint task of seed 004 over the batched Fossen model (state only, no PyBullet).

A Girona 500-like AUV (5 thrusters: 2 surge, 2 heave, 1 sway) must reach a waypoint and stay
there. Thousands of vehicles step together in one :class:`~uwrl.sim.hydrodynamics.FossenModel`
(NumPy, no Python loop over vehicles).

Observation, float32, 12 values (the seed's state vector, section 3 of the seed)::

    [0:3]   goal displacement  waypoint - position, world NED (x north, y east, z down), m
            (the seed: "Cartesian goal displacement ... between current position and goal";
            ``displacement_frame="body"`` expresses it in the body FRD frame instead,
            R^T (waypoint - position), x forward, y right, z down)
    [3:6]   roll, pitch, yaw   ZYX Euler angles of body FRD w.r.t. world NED, rad, in [-pi, pi)
    [6:12]  u, v, w, p, q, r   body FRD linear (m/s) and angular (rad/s) velocity

Action: 5 thruster commands in [-1, 1] (Box), in the vehicle file's thruster order
(girona500: surge_starboard, surge_port, heave_aft, heave_fore, sway). NaN/Inf or a value
outside [-1, 1] raises a one-line ``ValueError`` (nothing is clipped silently).

Reward (the seed, after its ref. [8]), d = |waypoint - position|::

    r = +10                                    if d < beta
    r = -1 - 9 (d - beta) / (beta_max - beta)  if beta <= d <= beta_max   (-1 at beta, -10 at beta_max)
    r = -10                                    if d > beta_max

Termination: the episode ends (``terminated``) when the vehicle is farther than ``bound`` from
the waypoint (``bound_from="goal"``, the seed: "if the goal displacement crossed this limit"
the state was reset) or from the origin (``bound_from="origin"``). ``truncated`` at
``max_steps``. With ``bound_exit="truncate"`` a bound exit ends the episode as ``truncated``
instead: a value-based learner then bootstraps through it, so leaving the bound is no escape
from the -10 rewards (with ``terminate`` it is, once the stages make most states negative:
an agent learns to leave). Success is judged on the distance at the end of the episode: ``info["success"]``
(tightest radius of ``success_radius``) and ``info["success_<r>cm"]`` (each radius) are true only
on the step that ends an episode, with the final distance below the radius; ``info["distance"]``
is the distance after every step (the final distance on the ending step).

Curriculum: :meth:`WaypointBatch.set_stage` changes ``beta``/``beta_max`` (and other episode
settings) for all envs at once; see :mod:`uwrl.train.curriculum`.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import asdict, dataclass, field

import gymnasium as gym
import numpy as np

from uwrl.registry import TASKS
from uwrl.sim.current import CurrentModel
from uwrl.sim.frames import quat_to_rotmat, wrap_angle
from uwrl.sim.hydrodynamics import FossenModel
from uwrl.sim.randomize import DOMAIN_STREAM, DomainRandomization, DomainSampler
from uwrl.sim.vehicles import VehicleParams, load_vehicle

__all__ = [
    "WaypointSettings", "WaypointBatch", "UnderwaterWaypointEnv", "waypoint_reward",
    "SEED_TEST_WAYPOINT", "OBS_SIZE", "make_underwater_waypoint", "success_key",
]

OBS_SIZE = 12
SEED_TEST_WAYPOINT = (2.0, 2.0, 0.0)  # the seed's test: from (0, 0, 0) to 2 m north, 2 m east (NED)

#: settings fixed when the vehicles are built; every other field may change between stages
_BUILD_FIELDS = ("vehicle", "control_period", "physics_hz", "current_mean", "current_std", "current_tau")


def _err(msg: str) -> ValueError:
    return ValueError(f"underwater_waypoint: {msg}")


def _finite(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v)


def _vec3(value, key: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in value)
    except TypeError:
        raise _err(f"{key} must be 3 numbers (got {value!r}) (fix: e.g. {key}=[0.0, 0.0, 0.0])") from None
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise _err(f"{key} must be 3 finite numbers (got {value!r}) (fix: e.g. {key}=[0.0, 0.0, 0.0])")
    return v


def success_key(radius: float) -> str:
    """Info key of the success flag at one radius: 0.25 -> ``success_25cm``, 0.125 -> ``success_12p5cm``."""
    return f"success_{radius * 100:g}cm".replace(".", "p")


@dataclass
class WaypointSettings:
    """Task settings; the experiment files fix every one and figures print them (SI units, NED)."""

    vehicle: str = "girona500"        # vehicle asset name (uwrl/sim/assets/vehicles) or a YAML path
    control_period: float = 0.1       # s per env step (thruster command held)
    physics_hz: float = 20.0          # RK4 rate; physics_hz * control_period must be an integer. 20 Hz
                                      # (2 substeps) stays within 1e-5 m / 2e-6 rad of 240 Hz over 20 s
                                      # of random thrust for the girona500 (a slow, well-damped vehicle)
    max_steps: int = 200              # truncation (20 s at the default period)
    bound: float = 4.35               # m; beyond it the episode terminates (the seed: 4.35 m throughout)
    bound_from: str = "goal"          # goal (the seed: goal displacement > bound) | origin
    bound_exit: str = "terminate"     # terminate (the seed's reset) | truncate (not an escape; see above)
    beta: float = 2.00                # m, +10 inside (the current curriculum stage)
    beta_max: float = 4.35            # m, -10 beyond
    displacement_frame: str = "world"  # world (NED, the seed's "Cartesian") | body (FRD)
    # waypoints
    waypoint_mode: str = "random"     # random (a new waypoint per episode) | fixed (``waypoint``)
    waypoint: tuple[float, float, float] = SEED_TEST_WAYPOINT  # m NED, fixed mode
    waypoint_box: tuple[float, float, float] = (3.0, 3.0, 1.0)  # m, half-extents N/E/D around the start
    waypoint_radius: float = 3.0      # m, random waypoints lie within this distance of the start ...
    waypoint_min_distance: float = 0.5  # m ... and at least this far from it
    # start state (the seed reset goal displacement, pose and velocity to random values)
    start_position: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m NED
    start_position_noise: float = 0.0  # m, uniform half-extent per axis
    start_yaw_range: float = 0.0      # rad, yaw uniform in [-range, range]
    start_velocity_noise: float = 0.0  # m/s, uniform half-extent of u, v, w
    # ocean current, world NED (off by default): mean + Gauss-Markov part (uwrl.sim.current)
    current_mean: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s
    current_std: float = 0.0          # m/s, stationary std per axis
    current_tau: float = 10.0         # s, correlation time
    # reporting
    success_radius: list[float] = field(default_factory=lambda: [0.25, 0.10])  # m, final distance

    def __post_init__(self) -> None:
        self.waypoint = _vec3(self.waypoint, "waypoint")
        self.waypoint_box = _vec3(self.waypoint_box, "waypoint_box")
        self.start_position = _vec3(self.start_position, "start_position")
        self.current_mean = _vec3(self.current_mean, "current_mean")
        try:
            r = self.success_radius
            self.success_radius = [float(x) for x in (r if hasattr(r, "__iter__") and not isinstance(r, str) else [r])]
        except (TypeError, ValueError):
            raise _err(f"success_radius must be a list of radii in m (got {self.success_radius!r}) "
                       f"(fix: e.g. success_radius=[0.25, 0.10])") from None
        for key in ("control_period", "physics_hz", "bound", "beta", "beta_max", "current_tau", "waypoint_radius"):
            v = getattr(self, key)
            if not (_finite(v) and v > 0):
                raise _err(f"{key} must be a finite number > 0 (got {v!r}) (fix: e.g. {key}={getattr(WaypointSettings, key)})")
        for key in ("waypoint_min_distance", "start_position_noise", "start_yaw_range", "start_velocity_noise", "current_std"):
            v = getattr(self, key)
            if not (_finite(v) and v >= 0):
                raise _err(f"{key} must be a finite number >= 0 (got {v!r}) (fix: e.g. {key}={getattr(WaypointSettings, key)})")
        if not (_finite(self.max_steps) and float(self.max_steps).is_integer() and self.max_steps >= 1):
            raise _err(f"max_steps must be an integer >= 1 (got {self.max_steps!r}) (fix: e.g. max_steps=200)")
        self.max_steps = int(self.max_steps)
        ratio = self.physics_hz * self.control_period
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise _err(f"physics_hz * control_period = {self.physics_hz:g} * {self.control_period:g} = {ratio:.6g} is not "
                       f"an integer number of physics steps (fix: e.g. physics_hz=20, control_period=0.1)")
        if not self.beta < self.beta_max:
            raise _err(f"need beta < beta_max (got beta={self.beta}, beta_max={self.beta_max}) (fix: e.g. beta=2.0, beta_max=4.35)")
        for key, allowed in (("bound_from", ("goal", "origin")), ("bound_exit", ("terminate", "truncate")),
                             ("displacement_frame", ("world", "body")),
                             ("waypoint_mode", ("random", "fixed"))):
            if getattr(self, key) not in allowed:
                raise _err(f"{key} must be one of {', '.join(allowed)} (got {getattr(self, key)!r}) (fix: {key}={allowed[0]})")
        if not self.success_radius or not all(math.isfinite(r) and r > 0 for r in self.success_radius):
            raise _err(f"success_radius must be a non-empty list of radii > 0 m (got {self.success_radius!r}) "
                       f"(fix: e.g. success_radius=[0.25, 0.10])")
        if min(self.waypoint_box) <= 0 and self.waypoint_mode == "random":
            raise _err(f"waypoint_box half-extents must be > 0 (got {self.waypoint_box}) (fix: e.g. [3.0, 3.0, 1.0])")
        if self.waypoint_min_distance >= min(self.waypoint_radius, float(np.linalg.norm(self.waypoint_box))):
            raise _err(f"waypoint_min_distance={self.waypoint_min_distance} leaves no room inside waypoint_radius="
                       f"{self.waypoint_radius} / waypoint_box={self.waypoint_box} (fix: lower it)")
        # every start must lie inside the bound, or episodes would end on their first step
        start_spread = self.start_position_noise * math.sqrt(3.0)
        start = np.asarray(self.start_position)
        if self.waypoint_mode == "fixed":
            goal_far = float(np.linalg.norm(np.asarray(self.waypoint) - start))
            wp_far = float(np.linalg.norm(self.waypoint))
        else:
            goal_far = min(self.waypoint_radius, float(np.linalg.norm(self.waypoint_box)))
            wp_far = float(np.linalg.norm(start)) + goal_far
        if self.bound_from == "goal" and goal_far + start_spread >= self.bound:
            raise _err(f"a start can be {goal_far + start_spread:.3g} m from its waypoint, not inside bound={self.bound} m "
                       f"(fix: a smaller waypoint_radius/start_position_noise or a larger bound)")
        if self.bound_from == "origin" and (float(np.linalg.norm(start)) + start_spread >= self.bound or wp_far >= self.bound):
            raise _err(f"the start or the waypoints reach {max(wp_far, float(np.linalg.norm(start)) + start_spread):.3g} m "
                       f"from the origin, not inside bound={self.bound} m (fix: move them inward or enlarge bound)")

    @property
    def substeps(self) -> int:
        return int(round(self.physics_hz * self.control_period))


def waypoint_reward(d, beta: float, beta_max: float) -> np.ndarray:
    """The seed's reward of distance(s) ``d`` (m): +10 inside beta, -1 -> -10 linearly from beta
    to beta_max, -10 beyond (float32)."""
    d = np.asarray(d, np.float64)
    ramp = -1.0 - 9.0 * (d - beta) / (beta_max - beta)
    return np.where(d < beta, 10.0, np.maximum(ramp, -10.0)).astype(np.float32)


class WaypointBatch:
    """N independent AUV episodes stepped together (the batched task core).

    ``reset(mask=None, waypoints=None, start=None)``: reset all rows or the rows of a boolean
    mask; ``waypoints`` (k, 3) / (3,) NED and ``start`` (k, 6) / (6,) eta (NED + ZYX Euler)
    override the sampled ones for those rows. Returns the observations of all rows (n, 12).
    """

    camera_topic = None   # state only: nothing to render
    obs_key = "observation"
    pose_size = 10        # position NED (3), quaternion body->NED xyzw (4), waypoint NED (3)

    def __init__(self, num_envs: int, settings: WaypointSettings | None = None, seed: int = 0,
                 vehicle: VehicleParams | None = None):
        self.n = int(num_envs)
        if self.n < 1:
            raise _err(f"num_envs must be >= 1 (got {num_envs})")
        self.s = settings or WaypointSettings()
        self.params = vehicle if vehicle is not None else load_vehicle(self.s.vehicle)
        self._domain_current = False   # set_domain added the current model (none configured)
        self.seed(seed)
        s = self.s
        current = None
        if s.current_std > 0 or any(v != 0 for v in s.current_mean):
            current = CurrentModel(self.n, mean=s.current_mean, std=s.current_std, tau=s.current_tau, rng=self.rng)
        self.model = FossenModel(self.params, self.n, physics_hz=s.physics_hz,
                                 control_hz=s.physics_hz / s.substeps, current=current)
        self.n_thrusters = self.model.n_thrusters
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.n_thrusters,), np.float32)
        self.waypoint = np.zeros((self.n, 3))
        self.steps = np.zeros(self.n, np.int64)
        self.dist = np.zeros(self.n, np.float32)
        self.obs = np.zeros((self.n, OBS_SIZE), np.float32)
        self.domain: DomainSampler | None = None    # set_domain: per-episode vehicle and current draws
        self.domain_draws: list[dict | None] = [None] * self.n

    def seed(self, seed: int) -> None:
        """One generator for everything random in the task (waypoints, starts, the current); the domain
        draws have their own stream of the same seed, so they move no waypoint."""
        self._seed = int(seed)
        self.rng = np.random.default_rng(seed)
        self.domain_rng = np.random.default_rng([int(seed), DOMAIN_STREAM])
        if getattr(self, "model", None) is not None and self.model.current is not None:
            self.model.current.rng = np.random.default_rng([int(seed), DOMAIN_STREAM, 1]) if self._domain_current \
                else self.rng

    def stream_state(self) -> dict:
        """What a checkpoint keeps beside ``rng`` (the trainer's ``env_rng``) so that a resumed run
        goes on with the next domain draws: their generator, and the current's when it is their own."""
        own_current = self._domain_current and self.model.current is not None
        return {"domain_rng": self.domain_rng.bit_generator.state,
                "current_rng": self.model.current.rng.bit_generator.state if own_current else None}

    def load_stream_state(self, state: dict) -> None:
        self.domain_rng.bit_generator.state = state["domain_rng"]
        if state.get("current_rng") is not None and self._domain_current:
            self.model.current.rng.bit_generator.state = state["current_rng"]

    def set_domain(self, randomization: DomainRandomization) -> None:
        """Randomise the vehicle and the current of every episode (uwrl.sim.randomize; the task renders
        no camera, so water, light and camera ranges are recorded as not applied)."""
        self.domain = DomainSampler(randomization, self.params) if randomization.active else None
        if self.domain is not None and "current" in self.domain.applied and self.model.current is None:
            s = self.s      # a current of the draws' own: its resets take nothing from the waypoints' generator
            self._domain_current = True
            self.model.current = CurrentModel(self.n, mean=s.current_mean, std=s.current_std, tau=s.current_tau,
                                              rng=np.random.default_rng([self._seed, DOMAIN_STREAM, 1]))

    def _draw_domain(self, idx: np.ndarray) -> None:
        d = self.domain
        draws = [d.draw(self.domain_rng) for _ in idx]
        if "vehicle" in d.applied:
            damping = [d.damping_of(x) for x in draws]
            self.model.vary(idx, mass_scale=[x["mass_scale"] for x in draws],
                            damping_linear=np.array([lin for lin, _ in damping]),
                            damping_quadratic=np.array([quad for _, quad in damping]),
                            thrust_scale=[x["thrust_scale"] for x in draws])
        if "current" in d.applied:
            self.model.current.mean[idx] = np.asarray(self.s.current_mean) + np.array([d.current_of(x) for x in draws])
        for i, x in zip(idx, draws):
            self.domain_draws[i] = x

    # -- curriculum ---------------------------------------------------------------------------
    def set_stage(self, beta: float | None = None, beta_max: float | None = None, **settings) -> None:
        """Change the reward thresholds (and any other episode setting, e.g. ``bound`` or
        ``waypoint_radius``) for all envs, from the next step on. Validated as a whole."""
        changes = dict(settings)
        if beta is not None:
            changes["beta"] = float(beta)
        if beta_max is not None:
            changes["beta_max"] = float(beta_max)
        fields = {f.name for f in dataclasses.fields(WaypointSettings)}
        bad = sorted(k for k in changes if k not in fields or k in _BUILD_FIELDS)
        if bad:
            allowed = ", ".join(sorted(fields - set(_BUILD_FIELDS)))
            raise _err(f"set_stage cannot change {', '.join(bad)} (fix: a stage may set {allowed})")
        self.s = dataclasses.replace(self.s, **changes)

    @property
    def stage(self) -> dict:
        return {"beta": self.s.beta, "beta_max": self.s.beta_max}

    @property
    def success_radii(self) -> list[float]:
        return list(self.s.success_radius)

    @property
    def control_period(self) -> float:
        return self.s.control_period

    # -- sampling -----------------------------------------------------------------------------
    def _sample_waypoints(self, k: int) -> np.ndarray:
        s = self.s
        if s.waypoint_mode == "fixed":
            return np.broadcast_to(np.asarray(s.waypoint), (k, 3)).copy()
        box = np.asarray(s.waypoint_box)
        out = np.empty((k, 3))
        filled = 0
        for _ in range(1000):   # rejection rounds over the whole batch (box ∩ shell), not a loop over vehicles
            cand = self.rng.uniform(-box, box, (max(2 * (k - filled), 16), 3))
            r = np.linalg.norm(cand, axis=1)
            cand = cand[(r <= s.waypoint_radius) & (r >= s.waypoint_min_distance)]
            take = min(len(cand), k - filled)
            out[filled:filled + take] = cand[:take]
            filled += take
            if filled == k:
                return out + np.asarray(s.start_position)
        raise _err("could not sample waypoints inside waypoint_box and waypoint_radius (fix: widen the sampling region)")

    def _sample_starts(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        s = self.s
        eta = np.zeros((k, 6))
        eta[:, :3] = s.start_position
        if s.start_position_noise > 0:
            eta[:, :3] += self.rng.uniform(-s.start_position_noise, s.start_position_noise, (k, 3))
        if s.start_yaw_range > 0:
            eta[:, 5] = self.rng.uniform(-s.start_yaw_range, s.start_yaw_range, k)
        nu = np.zeros((k, 6))
        if s.start_velocity_noise > 0:
            nu[:, :3] = self.rng.uniform(-s.start_velocity_noise, s.start_velocity_noise, (k, 3))
        return eta, nu

    # -- observation ---------------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        m = self.model
        q = m._quat   # read-only use of the model's state (no copies on the hot path)
        disp = self.waypoint - m._pos
        self.dist = np.linalg.norm(disp, axis=1).astype(np.float32)
        if self.s.displacement_frame == "body":
            disp = np.einsum("nji,nj->ni", quat_to_rotmat(q), disp)   # R^T (wp - p)
        obs = np.empty((self.n, OBS_SIZE), np.float32)
        obs[:, 0:3] = disp
        obs[:, 3:6] = wrap_angle(m.eta[:, 3:6])
        obs[:, 6:12] = m._nu
        if not np.isfinite(obs).all():
            rows = np.flatnonzero(~np.isfinite(obs).all(1))[:8].tolist()
            raise FloatingPointError(f"underwater_waypoint: non-finite state in env rows {rows} (fix: check the vehicle "
                                     f"parameters and physics_hz; the dynamics diverged)")
        self.obs = obs
        return obs

    def _out_of_bound(self) -> np.ndarray:
        if self.s.bound_from == "goal":
            return self.dist > self.s.bound
        return np.linalg.norm(self.model._pos, axis=1) > self.s.bound

    # -- API ----------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None, waypoints=None, start=None) -> np.ndarray:
        idx = np.arange(self.n) if mask is None else np.flatnonzero(np.asarray(mask).reshape(self.n))
        k = idx.size
        if k:
            wp = self._sample_waypoints(k) if waypoints is None else np.broadcast_to(
                np.asarray(waypoints, np.float64), (k, 3)).copy()
            eta, nu = self._sample_starts(k)
            if start is not None:
                eta = np.broadcast_to(np.asarray(start, np.float64), (k, 6)).copy()
                nu = np.zeros((k, 6))
            if not (np.isfinite(wp).all() and np.isfinite(eta).all()):
                raise _err("reset waypoints/start must be finite (fix: give NED metres and radians)")
            self.waypoint[idx] = wp
            if self.domain is not None:
                self._draw_domain(idx)
            self.model.reset(eta, nu, idx=None if mask is None else idx)
            self.steps[idx] = 0
            self._observe()
        return self.obs.copy()

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action)
        if a.size != self.n * self.n_thrusters:
            raise _err(f"action has shape {a.shape}, expected ({self.n}, {self.n_thrusters}) (fix: one row of thruster commands per env)")
        try:
            a = a.astype(np.float64).reshape(self.n, self.n_thrusters)
        except (TypeError, ValueError):
            raise _err(f"action of dtype {a.dtype} is not numeric (fix: float thruster commands in [-1, 1])") from None
        finite = np.isfinite(a)
        if not finite.all():
            rows = np.flatnonzero(~finite.all(1))[:8].tolist()
            raise _err(f"action contains NaN/Inf in env rows {rows} (fix: check the policy output; nothing is clipped)")
        if np.abs(a).max(initial=0.0) > 1.0 + 1e-6:
            rows = np.flatnonzero((np.abs(a) > 1.0 + 1e-6).any(1))[:8].tolist()
            raise _err(f"action outside [-1, 1] in env rows {rows} (max |a| = {np.abs(a).max():.4g}) "
                       f"(fix: squash or clip the policy output to the action space)")
        return np.clip(a, -1.0, 1.0)

    def step(self, action: np.ndarray):
        a = self._check_action(action)
        self.model.step(a)
        self.steps += 1
        obs = self._observe()
        d = self.dist
        reward = waypoint_reward(d, self.s.beta, self.s.beta_max)
        out = self._out_of_bound()
        terminated = out if self.s.bound_exit == "terminate" else np.zeros(self.n, bool)
        truncated = ~terminated & (out | (self.steps >= self.s.max_steps))
        done = terminated | truncated
        info = {"distance": d.copy(), "pose": self.pose_vector()}
        radii = self.s.success_radius
        for r in radii:
            info[success_key(r)] = done & (d < r)
        info["success"] = info[success_key(min(radii))]
        return obs.copy(), reward, terminated, truncated, info

    # -- recording ----------------------------------------------------------------------------
    def pose_vector(self) -> np.ndarray:
        """(N, 10) float32: position NED, quaternion (x, y, z, w) body FRD -> NED, waypoint NED."""
        return np.concatenate([self.model._pos, self.model._quat, self.waypoint], 1).astype(np.float32)

    @staticmethod
    def pose_topics(pose: np.ndarray) -> dict[str, np.ndarray]:
        """Topic -> points (K, 3) in world NED, from one ``pose_vector`` row: the vehicle, a
        0.5 m heading segment (vehicle -> 0.5 m ahead along body x) and the waypoint."""
        p = np.asarray(pose, np.float64)
        ahead = p[:3] + 0.5 * quat_to_rotmat(p[3:7])[:, 0]
        return {"/auv/position": p[None, :3].astype(np.float32),
                "/auv/heading": np.stack([p[:3], ahead]).astype(np.float32),
                "/auv/waypoint": p[None, 7:10].astype(np.float32)}

    def describe(self) -> dict:
        out = {**asdict(self.s), "observation": f"goal displacement ({self.s.displacement_frame} frame), roll/pitch/yaw, "
                                                f"body velocities u v w p q r"}
        if self.domain is not None:
            out["randomize"] = self.domain.describe()
        return out


class UnderwaterWaypointEnv(gym.Env):
    """``uwrl/UnderwaterWaypoint-v0``: one AUV. ``gymnasium.make("uwrl/UnderwaterWaypoint-v0",
    waypoint_mode="fixed")`` is the seed's test (0, 0, 0) -> (2, 2, 0) NED; any
    ``WaypointSettings`` field may be passed. ``reset(options={"waypoint": (3,), "start": (6,)})``
    places one episode by hand."""

    metadata = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, **settings):
        if render_mode is not None:
            raise _err(f"render_mode {render_mode!r} unsupported: the task is state only (fix: render_mode=None)")
        self.core = make_underwater_waypoint(WaypointSettings(**settings), None, 1, 0)   # the registry's builder
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        options = options or {}
        obs = self.core.reset(waypoints=options.get("waypoint"), start=options.get("start"))
        return obs[0], {"distance": float(self.core.dist[0])}

    def step(self, action):
        obs, r, term, trunc, info = self.core.step(np.asarray(action, np.float64).reshape(1, -1))
        out = {k: (float(v[0]) if k == "distance" else bool(v[0])) for k, v in info.items() if k != "pose"}
        return obs[0], float(r[0]), bool(term[0]), bool(trunc[0]), out

    def set_stage(self, **stage) -> None:
        self.core.set_stage(**stage)


@TASKS.register("underwater_waypoint", schema=WaypointSettings)
def make_underwater_waypoint(task_cfg, sim, num_envs: int, seed: int, threads: int = 1) -> WaypointBatch:
    """``task_cfg``: any object with WaypointSettings' fields as attributes (missing ones take the
    defaults). ``sim``: None (state only; the vehicle comes from ``task_cfg.vehicle``) or a
    :class:`VehicleParams`. ``threads`` is unused (NumPy)."""
    if sim is not None and not isinstance(sim, VehicleParams):
        raise _err(f"the task is state only and takes no {type(sim).__name__} sim (fix: use a sim entry that builds "
                   f"None or VehicleParams)")
    kw = {}
    for f in dataclasses.fields(WaypointSettings):
        if hasattr(task_cfg, f.name):
            v = getattr(task_cfg, f.name)
            kw[f.name] = list(v) if not isinstance(v, (str, int, float, bool)) and v is not None else v
    return WaypointBatch(num_envs, WaypointSettings(**kw), seed=seed, vehicle=sim)
