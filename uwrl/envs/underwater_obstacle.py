"""Underwater obstacle-avoidance task (seed 000 set-up; seed-001 controller's action mode) over the
PyBullet backend ``sim=underwater``: camera in, velocity commands out, tracked over the thrusters.

One :class:`~uwrl.sim.underwater.UnderwaterSim` (one PyBullet client, one procedural obstacle
field) per env; :class:`ObstacleBatch` steps them in a Python loop, each rendering its camera
once per control step. The vehicle starts at the scene's start point (``SceneConfig.start``),
at rest, heading north, at the held depth.

Actions (both go through :class:`uwrl.control.VelocityController` to the thrusters)
    * ``discrete`` (seed 000): ``Discrete(len(linear_speeds) * len(angular_rates))``, action
      ``a = i * len(angular_rates) + j`` = surge ``linear_speeds[i]`` m/s and yaw rate
      ``angular_rates[j]`` rad/s at the held depth. Default 10 actions: {0.4, 0.6} m/s x
      {+pi/3, +pi/6, 0, -pi/6, -pi/3} rad/s. Yaw rate is body FRD r: positive turns to starboard.
    * ``continuous`` (seed 001): ``Box([-1, 1]^3)`` = (surge, yaw rate, heave rate) as fractions
      of ``max_surge`` (m/s), ``max_yaw_rate`` (rad/s) and ``max_heave_rate`` (m/s, NED: positive
      goes down). The heave rate moves the depth reference, which stays ``depth_margin`` inside
      the scene's band [z_min, z_max].
    NaN/Inf, a value out of bounds or a wrong shape raises a one-line ``ValueError``; nothing is
    clipped.

Reward (seed 000): ``v cos(omega) dT`` per step, dT the control period. ``reward_velocity``
picks v and omega: ``measured`` (default) = the vehicle's body surge speed u and yaw rate r at
the end of the step; ``commanded`` = the commanded surge speed and yaw rate. ``reward=progress``
(beyond the seed) pays the step's displacement along north instead, so circling earns ~0. A collision (the
sim's ``collisions()``, the seafloor included) replaces the step's reward by
``collision_penalty`` (-5) and ends the episode; leaving the depth band by more than
``band_tolerance`` or the field's footprint (east beyond +-width/2, north behind -length/2)
is an escape: ``escape_penalty`` and the end.

No escape over the top: the scene's obstacles span [top_depth, floor] = [z_min - top_margin,
z_max + floor_margin], the depth reference is clamped inside the band and
``band_tolerance <= z_min - top_depth`` is checked (the obstacles' rise above the band), so the
vehicle's centre never gets above an obstacle's top before the episode ends.

Progress: ``distance_made_good`` = displacement along the field's axis (world north, from the
start toward the field's north edge), not path length: circling scores ~0, going straight at v
for t seconds scores ~v t. ``success`` = made good ``success_distance`` (default: all the way
to the north edge, ``length / 2 - start_north``) without collision; that also ends the episode
(``terminated``). ``info`` per env: ``success``, ``collision``, ``escape``,
``distance_made_good`` (m), ``path_length`` (m, horizontal), ``pose`` (position NED, quaternion
body->NED xyzw).

Observations (``observation``): ``rgb`` uint8 (3, H, W) channel-first (the underwater image,
``rgb_source=underwater``, or the clean render, ``clean``); ``depth`` float32 (1, H, W), planar
depth in metres (camera ``far`` where nothing is hit); ``both`` a ``Dict`` {"rgb", "depth"}.
H x W is the sim camera's size unless ``image_size`` = [width, height] resizes the render
(OpenCV area interpolation).

Privileged observation (``privileged=true``, for experts and their labels, never a student's
input): the observation becomes a ``Dict`` with the image key(s) above (``rgb`` keeps its name)
plus ``privileged_state`` (13,) float32 = position NED (m), quaternion body->NED xyzw, body
velocity nu (u, v, w m/s, p, q, r rad/s), and ``privileged_map`` (K, 6) float32 = the scene's
obstacle footprints, one row (north, east, yaw, length, width, shape): shape 1 = a circle of
diameter ``length`` (pillars; rocks by their bounding circle), 2 = a rectangle ``length`` x
``width`` along its own axes (boxes, walls, boundary walls), 0 = an empty row (K = the number
of obstacles the scene settings place; the seafloor is not listed).

Scene seeds (DESIGN.md §7): a core seeded with ``seed`` inside a split (``uwrl.splits``) gives
episode k of env i the scene seed ``lo + ((seed - lo) + k * n + i) mod (hi - lo)`` of that split
[lo, hi), so ``split_seed("test")`` evaluates on test scenes only and the same seed replays the
same scenes and, for the same actions, the same trajectories.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Optional

import gymnasium as gym
import numpy as np

from uwrl.control.velocity import ControllerGains, VelocityController
from uwrl.envs.actions import discrete_action
from uwrl.envs.sims import per_env_sims
from uwrl.registry import TASKS
from uwrl.sim.frames import quat_to_rotmat
from uwrl.sim.randomize import DOMAIN_STREAM, DomainRandomization, DomainSampler
from uwrl.sim.scenes import Scene, _counts
from uwrl.sim.underwater import UnderwaterConfig, UnderwaterSim, make_underwater
from uwrl.splits import SPLITS

__all__ = ["ObstacleSettings", "ObstacleBatch", "UnderwaterObstacleEnv", "make_underwater_obstacle",
           "SEED000_LINEAR", "SEED000_ANGULAR", "scene_seed", "footprint_rows", "PRIVILEGED_STATE", "PRIVILEGED_MAP"]

SEED000_LINEAR = (0.4, 0.6)                                                   # m/s
SEED000_ANGULAR = (math.pi / 3, math.pi / 6, 0.0, -math.pi / 6, -math.pi / 3)  # rad/s


PRIVILEGED_STATE, PRIVILEGED_MAP = "privileged_state", "privileged_map"
FOOTPRINT_CIRCLE, FOOTPRINT_RECT = 1.0, 2.0

_DEFAULT_SETS = {"linear_speeds": list(SEED000_LINEAR), "angular_rates": [round(w, 4) for w in SEED000_ANGULAR]}


def _err(msg: str) -> ValueError:
    return ValueError(f"underwater_obstacle: {msg}")


def _finite(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v)


@dataclass
class ObstacleSettings:
    """Task settings (SI units, NED); the experiment files fix every one and figures print them."""

    control_hz: Optional[float] = None    # Hz; None = the sim's control_hz, otherwise it must equal it
    physics_hz: Optional[float] = None    # Hz; None = the sim's physics_hz, otherwise it must equal it
    max_steps: int = 1000                 # truncation (50 s at 20 Hz)
    action_mode: str = "discrete"         # discrete (seed 000) | continuous (surge, yaw rate, heave rate)
    linear_speeds: list[float] = field(default_factory=lambda: list(SEED000_LINEAR))    # m/s, discrete
    angular_rates: list[float] = field(default_factory=lambda: list(SEED000_ANGULAR))   # rad/s, discrete
    max_surge: float = 0.6                # m/s at a[0] = +-1 (continuous)
    max_yaw_rate: float = math.pi / 3     # rad/s at a[1] = +-1
    max_heave_rate: float = 0.3           # m/s at a[2] = +-1 (NED, + = down)
    hold_depth: Optional[float] = None    # m NED, start and held depth; None = the band's centre
    depth_margin: float = 0.3             # m, the depth reference stays this far inside [z_min, z_max]
    band_tolerance: float = 0.4           # m beyond the band that ends the episode (<= z_min - scene top depth)
    observation: str = "rgb"              # rgb | depth | both
    rgb_source: str = "underwater"        # underwater (water model applied) | clean (the bare render)
    image_size: Optional[list[int]] = None  # [width, height] px; None = the sim camera's (416 x 128)
    privileged: bool = False              # add the true state and the obstacle footprints (experts' labels)
    collision_penalty: float = -5.0       # reward of a colliding step (the seed's -5); the episode ends
    escape_penalty: float = -5.0          # reward when the vehicle leaves the band or the field
    reward_velocity: str = "measured"     # measured (body u, r after the step) | commanded
    reward: str = "seed"                  # seed: v cos(omega) dT | progress: metres made good north in the step
    success_distance: Optional[float] = None  # m made good along north; None = to the field's north edge
    controller: ControllerGains = field(default_factory=ControllerGains)

    def __post_init__(self) -> None:
        self.controller = ControllerGains.from_mapping(self.controller)
        for key in ("control_hz", "physics_hz", "hold_depth", "success_distance"):
            v = getattr(self, key)
            if v is not None and not (_finite(v) and (v > 0 or key == "hold_depth" and v >= 0)):
                raise _err(f"{key} must be null or a finite number > 0 (got {v!r}) (fix: e.g. {key}=null)")
        if not (_finite(self.max_steps) and float(self.max_steps).is_integer() and self.max_steps >= 1):
            raise _err(f"max_steps must be an integer >= 1 (got {self.max_steps!r}) (fix: e.g. max_steps=1000)")
        self.max_steps = int(self.max_steps)
        for key, allowed in (("action_mode", ("discrete", "continuous")), ("observation", ("rgb", "depth", "both")),
                             ("rgb_source", ("underwater", "clean")), ("reward_velocity", ("measured", "commanded")),
                             ("reward", ("seed", "progress"))):
            if getattr(self, key) not in allowed:
                raise _err(f"{key} must be one of {', '.join(allowed)} (got {getattr(self, key)!r}) (fix: {key}={allowed[0]})")
        for key in ("linear_speeds", "angular_rates"):
            v = getattr(self, key)
            try:
                v = [float(x) for x in v]
            except (TypeError, ValueError):
                raise _err(f"{key} must be a list of numbers (got {v!r}) (fix: e.g. {key}={_DEFAULT_SETS[key]})") from None
            if not v or not all(math.isfinite(x) for x in v):
                raise _err(f"{key} must be a non-empty list of finite numbers (got {v!r}) (fix: e.g. "
                           f"{key}={_DEFAULT_SETS[key]})")
            setattr(self, key, v)
        if min(self.linear_speeds) < 0:
            raise _err(f"linear_speeds must be >= 0 m/s (got {self.linear_speeds}) (fix: forward speeds, e.g. [0.4, 0.6])")
        for key in ("max_surge", "max_yaw_rate", "max_heave_rate", "depth_margin", "band_tolerance"):
            v = getattr(self, key)
            if not (_finite(v) and (v > 0 or key == "depth_margin" and v >= 0)):
                raise _err(f"{key} must be a finite number > 0 (got {v!r}) (fix: e.g. {key}={getattr(ObstacleSettings, key)})")
        for key in ("collision_penalty", "escape_penalty"):
            v = getattr(self, key)
            if not (_finite(v) and v <= 0):
                raise _err(f"{key} must be a finite number <= 0 (got {v!r}) (fix: e.g. {key}=-5.0)")
        if self.image_size is not None:
            try:
                size = [int(x) for x in self.image_size]
                ok = len(size) == 2 and size == [x for x in self.image_size] and min(size) >= 1
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise _err(f"image_size must be null or [width, height] positive integers (got {self.image_size!r}) "
                           f"(fix: e.g. image_size=[84, 84])")
            self.image_size = size

    @property
    def n_actions(self) -> int:
        return len(self.linear_speeds) * len(self.angular_rates)


def _split_of(seed: int) -> tuple[int, int]:
    for lo, hi in SPLITS.values():
        if lo <= seed < hi:
            return lo, hi
    ranges = ", ".join(f"{k} {lo}..{hi - 1}" for k, (lo, hi) in SPLITS.items())
    raise _err(f"seed {seed} lies in no scene split ({ranges}) (fix: seed with uwrl.splits.split_seed(split, offset))")


def footprint_rows(scene: Scene, k: int) -> np.ndarray:
    """(k, 6) float32 footprints of the scene's obstacles (the ``privileged_map`` rows, module
    docstring); rows past the obstacles stay 0 (empty). Raises if the scene has more than k."""
    obs = [o for o in scene if o.kind != "seafloor"]
    if len(obs) > k:
        raise _err(f"the scene has {len(obs)} obstacles, the privileged map holds {k} "
                   f"(fix: a scene within the sim's scene settings, or privileged=false)")
    rows = np.zeros((k, 6), np.float32)
    for i, o in enumerate(obs):
        shape = FOOTPRINT_CIRCLE if o.kind in ("pillar", "rock") else FOOTPRINT_RECT
        rows[i] = (o.position[0], o.position[1], o.yaw, o.size[0], o.size[1], shape)
    return rows


def scene_seed(seed: int, env: int, episode: int, n: int) -> int:
    """Scene seed of episode ``episode`` of env ``env`` in a core of ``n`` envs seeded ``seed``."""
    lo, hi = _split_of(int(seed))
    return lo + (int(seed) - lo + int(episode) * int(n) + int(env)) % (hi - lo)


class ObstacleBatch:
    """``n`` obstacle-field episodes, one :class:`UnderwaterSim` each (the task core).

    ``sim``: one :class:`UnderwaterSim` per env (a list, as ``uwrl.build.make_core`` builds them
    through the sim registry); for direct use also one sim (env 0; the others are built from its
    config), an :class:`UnderwaterConfig` / mapping, or None (defaults). ``render=False`` skips the camera
    (observations keep their reset values): only for benchmarks of physics and control.
    """

    camera_topic = "/auv/camera"
    final_values = ("distance_made_good",)   # reported by the evaluation as the mean of its final values
    pose_size = 7   # position NED (3), quaternion body FRD -> NED xyzw (4)

    def __init__(self, num_envs: int, settings: ObstacleSettings | None = None, sim=None, seed: int = 0,
                 render: bool = True):
        self.n = int(num_envs)
        if self.n < 1:
            raise _err(f"num_envs must be >= 1 (got {num_envs}) (fix: num_envs=1 or more)")
        _split_of(int(seed))
        self.s = s = settings or ObstacleSettings()
        given = per_env_sims(sim, self.n, UnderwaterSim, "underwater_obstacle: ")
        if given is not None:
            first, cfg = given[0], given[0].cfg
        elif isinstance(sim, UnderwaterSim):
            first, cfg = sim, sim.cfg
        else:
            cfg, first = UnderwaterConfig.from_mapping(sim), None
        for key in ("control_hz", "physics_hz"):
            want = getattr(s, key)
            if want is not None and abs(float(want) - float(getattr(cfg, key))) > 1e-9:
                raise _err(f"task {key}={want:g} differs from the sim's {key}={getattr(cfg, key):g} "
                           f"(fix: set sim.{key}={want:g}, or task.{key}=null to take the sim's)")
        sc = cfg.scene
        room = sc.z_min - sc.top_depth    # obstacles rise this far above the band (top_margin, cut at the surface)
        if s.band_tolerance > room + 1e-12:
            raise _err(f"band_tolerance={s.band_tolerance} m exceeds the {room:g} m the obstacles rise above the band "
                       f"(scene top_margin, cut at the surface): the vehicle could rise over them "
                       f"(fix: band_tolerance <= {room:g} or a larger scene.top_margin/z_min)")
        self.depth_limits = (sc.z_min + s.depth_margin, sc.z_max - s.depth_margin)
        if not self.depth_limits[0] <= self.depth_limits[1]:
            raise _err(f"depth_margin={s.depth_margin} m leaves no depth inside the band [{sc.z_min}, {sc.z_max}] m "
                       f"(fix: depth_margin < {(sc.z_max - sc.z_min) / 2:g})")
        self.hold_depth = sc.band_center if s.hold_depth is None else float(s.hold_depth)
        if not self.depth_limits[0] - 1e-9 <= self.hold_depth <= self.depth_limits[1] + 1e-9:
            raise _err(f"hold_depth={self.hold_depth} m lies outside [{self.depth_limits[0]:g}, {self.depth_limits[1]:g}] m "
                       f"(the band [z_min, z_max] less depth_margin) (fix: choose a depth inside it or null)")
        self.far_edge = sc.length / 2 - sc.start[0]
        if self.far_edge <= 0:
            raise _err(f"scene start {sc.start} is at the field's north edge: nothing to cross (fix: start south of "
                       f"north={sc.length / 2:g})")
        self.success_distance = self.far_edge if s.success_distance is None else float(s.success_distance)
        if self.success_distance > self.far_edge + 1e-9:
            raise _err(f"success_distance={self.success_distance} m is beyond the field's north edge, "
                       f"{self.far_edge:g} m from the start (fix: success_distance <= {self.far_edge:g} or null)")
        self.sims = given or [first if first is not None else UnderwaterSim(cfg)] + [UnderwaterSim(cfg) for _ in range(self.n - 1)]
        self.cfg = cfg
        self.render_enabled = bool(render)
        sim0 = self.sims[0]
        self.params = sim0.params
        self.control_period = sim0.control_dt
        self.camera = sim0.camera
        self.controller = VelocityController(self.params, self.n, dt=self.control_period, gains=s.controller,
                                             depth_limits=self.depth_limits)
        # spaces (one env)
        cam_w, cam_h = self.camera.width, self.camera.height
        self.image_size = (cam_w, cam_h) if s.image_size is None else tuple(s.image_size)
        W, H = self.image_size
        far = np.float32(self.camera.far)
        rgb_space = gym.spaces.Box(0, 255, (3, H, W), np.uint8)
        depth_space = gym.spaces.Box(np.float32(0.0), far, (1, H, W), np.float32)
        if s.observation == "both":
            self.observation_space = gym.spaces.Dict({"rgb": rgb_space, "depth": depth_space})
        else:
            self.observation_space = rgb_space if s.observation == "rgb" else depth_space
        counts = _counts(sc)[0]
        self.map_rows = sc.n_walls + sum(counts.values()) + (4 if sc.enclose else 0)
        self._footprints = np.zeros((self.n, self.map_rows, 6), np.float32)
        if s.privileged:
            images = (dict(self.observation_space.spaces) if s.observation == "both"
                      else {s.observation: self.observation_space})
            inf = np.float32(np.inf)
            self.observation_space = gym.spaces.Dict({
                **images, PRIVILEGED_STATE: gym.spaces.Box(-inf, inf, (13,), np.float32),
                PRIVILEGED_MAP: gym.spaces.Box(-inf, inf, (self.map_rows, 6), np.float32)})
        if s.action_mode == "discrete":
            self.action_space = gym.spaces.Discrete(s.n_actions)
            self._table = np.array([(v, w) for v in s.linear_speeds for w in s.angular_rates], np.float64)
        else:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
            self._scale = np.array([s.max_surge, s.max_yaw_rate, s.max_heave_rate])
        # state
        self._rgb = np.zeros((self.n, 3, H, W), np.uint8)
        self._depth = np.zeros((self.n, 1, H, W), np.float32)
        self.steps = np.zeros(self.n, np.int64)
        self.episode = np.zeros(self.n, np.int64)
        self.scene_seeds = np.full(self.n, -1, np.int64)
        self.start = np.zeros((self.n, 3))
        self.pos = np.zeros((self.n, 3))
        self.quat = np.zeros((self.n, 4))
        self.quat[:, 3] = 1.0
        self.eta = np.zeros((self.n, 6))
        self.nu = np.zeros((self.n, 6))
        self.made_good = np.zeros(self.n)
        self.path_length = np.zeros(self.n)
        self._ready = np.zeros(self.n, bool)
        self.domain: DomainSampler | None = None     # set_domain: per-episode draws of water, vehicle, current ...
        self.domain_draws: list[dict | None] = [None] * self.n
        self.seed(seed)

    def set_domain(self, randomization: DomainRandomization) -> None:
        """Randomise each episode (uwrl.sim.randomize) around the sims' configured water, optics and
        vehicle; the draw of env i's episode comes from its scene seed, so the same seed replays it."""
        sim0 = self.sims[0]
        self.domain = DomainSampler(randomization, sim0.params, sim0.water, sim0.optics) if randomization.active else None
        self._domain_nominal = [np.array(sim.current.mean[0]) for sim in self.sims]

    def _draw_domain(self, i: int, scene_seed: int) -> None:
        d, sim = self.domain, self.sims[i]
        draw = d.draw(np.random.default_rng([int(scene_seed), DOMAIN_STREAM]))
        sim.set_conditions(water=d.water_of(draw), optics=d.optics_of(draw), params=d.vehicle_of(draw),
                           current_mean=self._domain_nominal[i] + d.current_of(draw))
        self.domain_draws[i] = draw

    # -- seeding --------------------------------------------------------------------------------
    def seed(self, seed: int) -> None:
        """Scene seeds restart from ``seed`` (which must lie in a split); episode counters reset."""
        seed = int(seed)
        _split_of(seed)
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        self.episode[:] = 0

    def stream_state(self) -> dict:
        """What a checkpoint keeps so that a resumed run goes on with the next scene seeds (and so
        the next domain draws) instead of replaying the first ones: the episode counters."""
        return {"episode": self.episode.tolist()}

    def load_stream_state(self, state: dict) -> None:
        episode = np.asarray(state["episode"], np.int64)
        if episode.shape != (self.n,):
            raise _err(f"the checkpoint counts episodes of {episode.size} envs, this core has {self.n} "
                       f"(fix: resume with the run's own trainer.num_envs)")
        self.episode[:] = episode

    # -- state ----------------------------------------------------------------------------------
    def _read(self, i: int) -> None:
        eta, nu, quat = self.sims[i].state()
        self.eta[i] = eta
        self.nu[i] = nu
        self.pos[i] = eta[:3]
        self.quat[i] = quat

    def _render(self, i: int) -> None:
        s, sim = self.s, self.sims[i]
        want_rgb, want_depth = s.observation != "depth", s.observation != "rgb"
        size = self.image_size
        if size == (self.camera.width, self.camera.height):     # straight into the observation arrays
            sim.observe(self._rgb[i] if want_rgb else None, self._depth[i, 0] if want_depth else None,
                        source=s.rgb_source, position=self.pos[i], quat=self.quat[i])
            if want_depth:
                np.clip(self._depth[i, 0], 0.0, self.camera.far, out=self._depth[i, 0])
            return
        import cv2

        H, W = self.camera.height, self.camera.width
        rgb = np.empty((3, H, W), np.uint8) if want_rgb else None
        depth = np.empty((H, W), np.float32) if want_depth else None
        sim.observe(rgb, depth, source=s.rgb_source, position=self.pos[i], quat=self.quat[i])
        if want_rgb:
            img = cv2.resize(np.ascontiguousarray(rgb.transpose(1, 2, 0)), size, interpolation=cv2.INTER_AREA)
            self._rgb[i] = img.transpose(2, 0, 1)
        if want_depth:
            np.clip(cv2.resize(depth, size, interpolation=cv2.INTER_AREA), 0.0, self.camera.far, out=self._depth[i, 0])

    @property
    def obs_key(self) -> str:
        """TorchRL key of the observation: ``pixels`` (rgb), ``depth``, or ``rgb`` for ``both`` (whose
        Dict puts ``rgb`` and ``depth`` side by side)."""
        return {"rgb": "rgb" if self.s.privileged else "pixels", "depth": "depth", "both": "rgb"}[self.s.observation]

    def _obs(self):
        if not self.s.privileged:
            if self.s.observation == "rgb":
                return self._rgb.copy()
            if self.s.observation == "depth":
                return self._depth.copy()
            return {"rgb": self._rgb.copy(), "depth": self._depth.copy()}
        out = {}
        if self.s.observation != "depth":
            out["rgb"] = self._rgb.copy()
        if self.s.observation != "rgb":
            out["depth"] = self._depth.copy()
        out[PRIVILEGED_STATE] = np.concatenate([self.pos, self.quat, self.nu], 1).astype(np.float32)
        out[PRIVILEGED_MAP] = self._footprints.copy()
        return out

    # -- API ------------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None, scene: Scene | list | None = None):
        """Reset all envs or those of a boolean mask: each gets its next scene seed (or ``scene``,
        one :class:`Scene` for all of them or a list with one per reset env, e.g. hand-built for
        a test; start, band and field size still come from the sim's scene settings) and starts
        at the start point at rest, heading north, at the held depth."""
        idx = np.arange(self.n) if mask is None else np.flatnonzero(np.asarray(mask).reshape(self.n))
        scenes = scene if isinstance(scene, (list, tuple)) else [scene] * idx.size
        if len(scenes) != idx.size:
            raise _err(f"reset got {len(scenes)} scenes for {idx.size} envs (fix: one scene per reset env)")
        for i, sc in zip(idx, scenes):
            sim = self.sims[i]
            if sc is None:
                seed = scene_seed(self._seed, i, self.episode[i], self.n)
                self.episode[i] += 1
                sim.current.rng = np.random.default_rng([seed, 1])     # the Gauss-Markov current, per scene
                if self.domain is not None:
                    self._draw_domain(i, seed)
                sim.reset(seed=seed, eta=self._start_eta())
            else:
                seed = sc.seed
                sim.current.rng = np.random.default_rng([int(seed), 2])
                if self.domain is not None:
                    self._draw_domain(i, seed)
                sim.reset(scene=sc, eta=self._start_eta())
            self.scene_seeds[i] = seed
            if self.s.privileged:
                self._footprints[i] = footprint_rows(sim.scene, self.map_rows)
            self._read(i)
            self.start[i] = self.pos[i]
            self._render(i)
        if idx.size:
            self.controller.reset(np.isin(np.arange(self.n), idx), depth=self.hold_depth)
            self.steps[idx] = 0
            self.made_good[idx] = 0.0
            self.path_length[idx] = 0.0
            self._ready[idx] = True
        return self._obs()

    def _start_eta(self) -> list[float]:
        sc = self.cfg.scene
        return [sc.start[0], sc.start[1], self.hold_depth, 0.0, 0.0, 0.0]

    def _commands(self, action) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Validated action -> (surge m/s, yaw rate rad/s, heave rate m/s or None = hold depth)."""
        a = np.asarray(action)
        if self.s.action_mode == "discrete":
            if a.size != self.n:
                raise _err(f"action has shape {a.shape}, expected ({self.n},) (fix: one action index per env)")
            if a.dtype.kind not in "iuf":
                raise _err(f"action of dtype {a.dtype} is not an index (fix: integers in [0, {self.s.n_actions - 1}])")
            a = a.reshape(self.n)
            if a.dtype.kind == "f":
                if not np.isfinite(a).all():
                    raise _err(f"action contains NaN/Inf in env rows {np.flatnonzero(~np.isfinite(a))[:8].tolist()} "
                               f"(fix: check the policy output)")
                if (a != np.round(a)).any():
                    raise _err(f"action {a[a != np.round(a)][:4].tolist()} is not an integer index "
                               f"(fix: integers in [0, {self.s.n_actions - 1}])")
                a = a.astype(np.int64)
            bad = (a < 0) | (a >= self.s.n_actions)
            if bad.any():
                raise _err(f"action {a[bad][:4].tolist()} outside [0, {self.s.n_actions - 1}] in env rows "
                           f"{np.flatnonzero(bad)[:8].tolist()} (fix: one of the {self.s.n_actions} discrete actions)")
            cmd = self._table[a]
            return cmd[:, 0], cmd[:, 1], None
        if a.size != self.n * 3:
            raise _err(f"action has shape {a.shape}, expected ({self.n}, 3) (fix: (surge, yaw rate, heave rate) in [-1, 1] per env)")
        try:
            a = a.astype(np.float64).reshape(self.n, 3)
        except (TypeError, ValueError):
            raise _err(f"action of dtype {a.dtype} is not numeric (fix: floats in [-1, 1])") from None
        finite = np.isfinite(a)
        if not finite.all():
            raise _err(f"action contains NaN/Inf in env rows {np.flatnonzero(~finite.all(1))[:8].tolist()} "
                       f"(fix: check the policy output; nothing is clipped)")
        if np.abs(a).max(initial=0.0) > 1.0 + 1e-6:
            raise _err(f"action outside [-1, 1] in env rows {np.flatnonzero((np.abs(a) > 1.0 + 1e-6).any(1))[:8].tolist()} "
                       f"(max |a| = {np.abs(a).max():.4g}) (fix: squash or clip the policy output to the action space)")
        cmd = np.clip(a, -1.0, 1.0) * self._scale
        return cmd[:, 0], cmd[:, 1], cmd[:, 2]

    def step(self, action, active: np.ndarray | None = None):
        """``active`` (n,) bool, optional: only those envs advance (physics and camera); the others
        keep their state (an evaluator's finished episodes). Their outputs mean nothing."""
        if not self._ready.all():
            raise _err(f"step before reset in env rows {np.flatnonzero(~self._ready)[:8].tolist()} (fix: call reset() first)")
        surge, yaw, heave = self._commands(action)
        s, sc, dt = self.s, self.cfg.scene, self.control_period
        if heave is None:
            thr = self.controller(self.eta, self.nu, surge, yaw, depth=self.hold_depth)
        else:
            thr = self.controller(self.eta, self.nu, surge, yaw, heave_rate=heave)
        collision = np.zeros(self.n, bool)
        prev = self.pos.copy()
        for i, sim in enumerate(self.sims):
            if active is not None and not active[i]:
                continue
            sim.step(thr[i])
            collision[i] = bool(sim.collisions())
            self._read(i)
            if self.render_enabled:
                self._render(i)
        self.steps += 1
        self.path_length += np.hypot(*(self.pos[:, :2] - prev[:, :2]).T)
        self.made_good = self.pos[:, 0] - self.start[:, 0]
        if s.reward == "progress":          # beyond the seed: circling earns nothing, crossing earns the metres
            reward = self.pos[:, 0] - prev[:, 0]
        else:
            if s.reward_velocity == "measured":
                v, w = self.nu[:, 0], self.nu[:, 5]
            else:
                v, w = surge, yaw
            reward = v * np.cos(w) * dt
        z = self.pos[:, 2]
        escape = ((z < sc.z_min - s.band_tolerance) | (z > sc.z_max + s.band_tolerance)
                  | (np.abs(self.pos[:, 1]) > sc.width / 2) | (self.pos[:, 0] < -sc.length / 2)) & ~collision
        success = (self.made_good >= self.success_distance) & ~collision & ~escape
        reward = np.where(collision, s.collision_penalty, np.where(escape, s.escape_penalty, reward)).astype(np.float32)
        terminated = collision | escape | success
        truncated = ~terminated & (self.steps >= s.max_steps)
        info = {"success": success, "collision": collision, "escape": escape,
                "distance_made_good": self.made_good.astype(np.float32),
                "path_length": self.path_length.astype(np.float32), "pose": self.pose_vector()}
        return self._obs(), reward, terminated, truncated, info

    # -- recording ------------------------------------------------------------------------------
    def camera_frame(self, row):
        """The image to record from one env's observation: RGB (H, W, 3) uint8, or depth (H, W) m."""
        if isinstance(row, dict):
            row = row["rgb"] if "rgb" in row else row["depth"]
        row = np.asarray(row)
        return np.ascontiguousarray(row.transpose(1, 2, 0)) if row.shape[0] == 3 else row[0]

    def scene_boxes(self, i: int) -> dict[str, np.ndarray]:
        """Topic -> (K, 14) boxes of env i's present scene for the recording: centre NED,
        quaternion xyzw (yaw about down), full size, colour rgba (obstacles by bounding box)."""
        rows = []
        for o in self.sims[i].scene:
            h = o.yaw / 2
            rows.append([*o.position, 0.0, 0.0, math.sin(h), math.cos(h), *o.size, *o.color])
        return {"/auv/scene": np.array(rows, np.float64).reshape(-1, 14)}

    def pose_vector(self) -> np.ndarray:
        """(N, 7) float32: position NED (m), quaternion (x, y, z, w) body FRD -> NED."""
        return np.concatenate([self.pos, self.quat], 1).astype(np.float32)

    @staticmethod
    def pose_topics(pose: np.ndarray) -> dict[str, np.ndarray]:
        """Topic -> points (K, 3) in world NED from one ``pose_vector`` row: the vehicle and a 0.5 m
        heading segment along body x."""
        p = np.asarray(pose, np.float64)
        ahead = p[:3] + 0.5 * quat_to_rotmat(p[3:7])[:, 0]
        return {"/auv/position": p[None, :3].astype(np.float32),
                "/auv/heading": np.stack([p[:3], ahead]).astype(np.float32)}

    def describe(self) -> dict:
        s, cfg = self.s, self.cfg
        out = asdict(s)
        out.update({
            "control_hz": cfg.control_hz, "physics_hz": cfg.physics_hz, "control_period_s": self.control_period,
            "vehicle": self.params.name, "camera": f"{self.camera.width}x{self.camera.height}, hfov {cfg.camera.hfov_deg} deg",
            "image_size": list(self.image_size), "water": getattr(self.sims[0].water, "name", str(cfg.water)),
            "hold_depth_m": self.hold_depth, "depth_limits_m": list(self.depth_limits),
            "scene": asdict(cfg.scene), "success_distance_m": self.success_distance,
            "actions": (f"discrete {s.n_actions}: surge {s.linear_speeds} m/s x yaw rate "
                        f"{[round(w, 4) for w in s.angular_rates]} rad/s at the held depth") if s.action_mode == "discrete"
                       else (f"continuous [-1, 1]^3 x (surge {s.max_surge} m/s, yaw rate {s.max_yaw_rate:.4g} rad/s, "
                             f"heave rate {s.max_heave_rate} m/s)"),
            "reward": (f"v cos(omega) dT ({s.reward_velocity} v, omega)" if s.reward == "seed"
                       else "metres made good north in the step") + f", {s.collision_penalty} and the end on collision",
            "progress": "distance made good = displacement along world north (the field's axis) from the start, "
                        "not path length",
            "success": f"made good {self.success_distance:g} m (the field's north edge is {self.far_edge:g} m away) "
                       f"without collision or escape",
        })
        if self.domain is not None:
            out["randomize"] = self.domain.describe()
        return out

    def close(self) -> None:
        for sim in self.sims:
            sim.close()


class UnderwaterObstacleEnv(gym.Env):
    """``uwrl/UnderwaterObstacle-v0``: one vehicle in an obstacle field. Any ``ObstacleSettings``
    field may be passed, and ``sim`` = a mapping of :class:`UnderwaterConfig` fields (e.g.
    ``sim={"camera": {"width": 84, "height": 84}}``). ``reset(seed=s)`` restarts the scene
    sequence at seed ``s`` (a split seed; default the train split); ``options={"scene": Scene}``
    plays a given scene."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None, sim: Mapping[str, Any] | None = None, seed: int = 0, **settings):
        if render_mode not in (None, "rgb_array"):
            raise _err(f"render_mode {render_mode!r} unsupported (fix: None or 'rgb_array')")
        s = ObstacleSettings(**settings)
        cfg = dict(sim or {})
        for key in ("control_hz", "physics_hz"):   # a task rate given here builds the sim with it
            if getattr(s, key) is not None:
                cfg.setdefault(key, getattr(s, key))
        self.core = make_underwater_obstacle(s, make_underwater(cfg), 1, seed)   # the registry's builders
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.core.control_period))}

    def _one(self, obs):
        return {k: v[0] for k, v in obs.items()} if isinstance(obs, dict) else obs[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        obs = self.core.reset(scene=(options or {}).get("scene"))
        return self._one(obs), {"scene_seed": int(self.core.scene_seeds[0])}

    def step(self, action):
        discrete = self.core.s.action_mode == "discrete"
        a = discrete_action(action, self.core.s.n_actions, "underwater_obstacle") if discrete else np.asarray(action).reshape(1, -1)
        obs, r, term, trunc, info = self.core.step(a)
        out = {k: (bool(v[0]) if v.dtype == bool else float(v[0])) for k, v in info.items() if k != "pose"}
        return self._one(obs), float(r[0]), bool(term[0]), bool(trunc[0]), out

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        sim = self.core.sims[0]
        return sim.render()["underwater"]

    def close(self) -> None:
        self.core.close()


@TASKS.register("underwater_obstacle", schema=ObstacleSettings, sim_per_env=True)
def make_underwater_obstacle(task_cfg, sim, num_envs: int, seed: int, threads: int = 1) -> ObstacleBatch:
    """``task_cfg``: any object with ObstacleSettings' fields as attributes (missing ones take the
    defaults). ``sim``: the ``num_envs`` :class:`UnderwaterSim` of ``sim=underwater`` (a list, one
    PyBullet world per env) or, for direct use, one (env 0) or an UnderwaterConfig/mapping.
    ``threads`` is unused (the sims render one after the other)."""
    if not isinstance(sim, (UnderwaterSim, UnderwaterConfig, Mapping)) and not (
            isinstance(sim, (list, tuple)) and sim and isinstance(sim[0], UnderwaterSim)):
        what = "no sim (a state-only backend such as sim=fossen)" if sim is None else f"a {type(sim).__name__}"
        raise _err(f"the task needs the PyBullet camera sim, got {what} (fix: sim=underwater)")
    kw = {}
    for f in dataclasses.fields(ObstacleSettings):
        if hasattr(task_cfg, f.name):
            v = getattr(task_cfg, f.name)
            if f.name != "controller" and v is not None and not isinstance(v, (str, int, float, bool)):
                v = list(v)
            kw[f.name] = v
    return ObstacleBatch(num_envs, ObstacleSettings(**kw), sim=sim, seed=seed)
