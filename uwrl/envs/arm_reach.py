"""Arm-reaching task of seed 002 over the ``arm2d`` backend: pixels in, 9 joint moves out.

Reward (seed, algorithm 2): +1 when the nearer end effector gets closer to the target, -1 when
it gets farther, 0 otherwise. The episode ends on success (either end effector within the
success radius), when the summed reward drops below -1 (``early_end``), or at the step limit (truncation).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

from uwrl.envs.actions import discrete_action
from uwrl.registry import TASKS
from uwrl.sim.arm2d import ArmGeometry, ArmRenderer, end_effectors, forward_kinematics


@dataclass
class ArmReachSettings:
    """Task settings; the experiment files fix every one and figures print them."""

    dtheta: float = 0.1            # rad per action on the moved joint
    success_radius: float = 0.15   # m, either end effector
    noise_std: float = 0.0         # Gaussian image noise, grey levels (agent B, C)
    target_speed: float = 0.0      # m per step (agent C); 0 = target fixed for the episode
    max_steps: int = 100
    frame_stack: int = 4
    image_size: int = 84
    min_start_distance: float = 0.5  # m between the start end effectors and the target
    # uwrl's extension (defaults = the seed): the seed's sign-of-progress reward can be farmed by
    # cycles (approach in many small steps, retreat in one big one); "potential" pays the
    # progress itself, (d_prev - d) / reward_scale, whose sum over any cycle is zero.
    reward: str = "sign"           # sign | potential
    reward_scale: float = 0.1      # m of progress worth 1 (potential)
    success_bonus: float = 0.0     # added on success
    step_cost: float = 0.0         # subtracted every step, so parking (no-op forever) is not free
    # the seed's rule: an episode also ends (terminated) once its summed reward drops below -1;
    # false: only success or the step limit end it (a potential reward's small losses then do not)
    early_end: bool = True
    # pixels (the seed) | state: a float vector (joint angles / pi, target, both end effectors, m)
    # instead of images -- a diagnostic that separates learning the task from learning to see it
    observation: str = "pixels"

    def __post_init__(self) -> None:
        # key -> (low, high, low allowed): finite numbers inside these, so no setting can make an
        # angle, a frame or a reward NaN/Inf
        for key, (lo, hi, lo_ok) in _RANGES.items():
            v = getattr(self, key)
            if not (_real(v) and math.isfinite(v) and (lo <= v if lo_ok else lo < v) and v <= hi):
                where = (f"in {'[' if lo_ok else '('}{lo:g}, {hi:g}]" if math.isfinite(hi) else
                         f"{'>=' if lo_ok else '>'} {lo:g}" if math.isfinite(lo) else "")
                raise _err(f"{key} must be a finite number {where} (got {v!r}) "
                           f"(fix: e.g. task.{key}={getattr(ArmReachSettings, key)})".replace("  ", " "))
        if self.success_radius >= self.min_start_distance:
            raise _err(f"success_radius={self.success_radius} must be < min_start_distance={self.min_start_distance}, "
                       f"or episodes start inside the target (fix: e.g. task.success_radius=0.15 task.min_start_distance=0.5)")
        for key in ("max_steps", "frame_stack", "image_size"):
            v = getattr(self, key)
            if not (_real(v) and float(v).is_integer() and v >= 1):
                raise _err(f"{key} must be an integer >= 1 (got {v!r}) (fix: e.g. task.{key}={getattr(ArmReachSettings, key)})")
            setattr(self, key, int(v))
        if not isinstance(self.early_end, (bool, np.bool_)):
            raise _err(f"early_end must be true or false (got {self.early_end!r}) (fix: task.early_end=true)")
        for key, allowed in (("observation", ("pixels", "state")), ("reward", ("sign", "potential"))):
            if getattr(self, key) not in allowed:
                raise _err(f"{key} must be one of {', '.join(allowed)} (got {getattr(self, key)!r}) (fix: task.{key}={allowed[0]})")


# ArmReachSettings' numbers: (low, high, low allowed). Upper bounds: dtheta past half a turn per
# action, a success radius or start distance beyond the 3.2 m tall camera frame, noise past the
# 255 grey levels, a target faster per step than the shortest link (0.5 m, conf/sim/arm2d.yaml)
# are not the task. reward_scale >= 1e-6 m keeps (d_prev - d) / reward_scale far below float32's
# 3.4e38 for any progress within the frame.
_RANGES = {"dtheta": (0.0, math.pi, False), "success_radius": (0.0, 3.2, False), "noise_std": (0.0, 255.0, True),
           "target_speed": (0.0, 0.5, True), "min_start_distance": (0.0, 3.2, True),
           "reward_scale": (1e-6, math.inf, True), "success_bonus": (-math.inf, math.inf, True),
           "step_cost": (0.0, math.inf, True)}


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _err(msg: str) -> ValueError:
    return ValueError(f"arm_reach: {msg}")


# The seed's agents (table 3). conf/exp/arm_dqn_{a,b,c}.yaml carry the same numbers (tested).
ARM_REACH_VARIANTS = {
    "A": dict(noise_std=0.0, target_speed=0.0),     # ideal: no image noise, fixed target
    "B": dict(noise_std=20.0, target_speed=0.0),    # image noise, fixed target
    "C": dict(noise_std=20.0, target_speed=0.01),   # image noise, moving target
}

N_ACTIONS = 9  # joint j in {0, 1, 2} moved by {-dtheta, 0, +dtheta}: action = 3 j + k
STATE_SIZE = 9  # observation="state": q / pi (3), target (2), left and right end effectors (4)


class ArmReachBatch:
    """N independent episodes stepped and rendered together (the batched core)."""

    def __init__(self, num_envs: int, settings: ArmReachSettings | None = None,
                 geometry: ArmGeometry | None = None, seed: int = 0, render_threads: int = 1):
        self.n = int(num_envs)
        self.s = settings or ArmReachSettings()
        self.g = geometry or ArmGeometry()
        self.renderer = ArmRenderer(self.g, self.s.image_size, self.s.image_size)
        self.render_threads = render_threads
        self.lo = np.asarray(self.g.joint_low, np.float32)
        self.hi = np.asarray(self.g.joint_high, np.float32)
        moves = np.zeros((N_ACTIONS, 3), np.float32)
        for a in range(N_ACTIONS):
            moves[a, a // 3] = (a % 3 - 1) * self.s.dtheta
        self.moves = moves
        k, size = self.s.frame_stack, self.s.image_size
        self.state_obs = self.s.observation == "state"
        if self.state_obs:
            self.observation_space = gym.spaces.Box(-np.inf, np.inf, (STATE_SIZE,), np.float32)
            self.camera_topic, self.obs_key = None, "observation"
        else:
            self.observation_space = gym.spaces.Box(0, 255, (k, size, size), np.uint8)
        self.action_space = gym.spaces.Discrete(N_ACTIONS)
        self.q = np.zeros((self.n, 3), np.float32)
        self.target = np.zeros((self.n, 2), np.float32)
        self.target_vel = np.zeros((self.n, 2), np.float32)
        self.steps = np.zeros(self.n, np.int64)
        self.ret = np.zeros(self.n, np.float32)
        self.dist = np.zeros(self.n, np.float32)
        self.stack = np.zeros((self.n, k, size, size), np.uint8)
        # per joint (anchor, steps): 0 = the episode's start angle, 1 / 2 = the low / high limit a
        # clipped move stopped at; the angle is anchor + steps * dtheta (see discrete_state)
        self.anchor = np.zeros((self.n, 3), np.int64)
        self.k = np.zeros((self.n, 3), np.int64)
        self.seed(seed)

    def seed(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self._noise_field = None
        self._noise_seed = int(seed)

    # -- state --------------------------------------------------------------------------------
    def _reachable(self, p: np.ndarray) -> np.ndarray:
        """Targets an end effector can touch, above the body and inside the camera frame."""
        g = self.g
        inside = (np.abs(p[:, 0]) < g.extent_x[1] - 0.2) & (p[:, 1] > g.base_y + 0.3) & (p[:, 1] < g.extent_y[1] - 0.2)
        d_base = np.minimum(np.hypot(p[:, 0] - g.base_x, p[:, 1] - g.base_y),
                            np.hypot(p[:, 0] + g.base_x, p[:, 1] - g.base_y))
        return inside & (d_base < 0.95 * g.reach)

    def _sample(self, idx: np.ndarray) -> None:
        """Random joint angles, and a target at the end effector of other random joint angles
        (so it is reachable) far enough from where the arms start."""
        todo = idx
        draws = 0
        while todo.size:
            draws += 1
            if draws > 10_000:         # a start far enough from a target is found in a few draws
                raise _err(f"no start lies {self.s.min_start_distance} m from a reachable target "
                           f"(fix: a smaller task.min_start_distance, e.g. 0.5)")
            m = todo.size
            self.q[todo] = self.rng.uniform(self.lo, self.hi, (m, 3))
            q_t = self.rng.uniform(self.lo, self.hi, (m, 3)).astype(np.float32)
            side = self.rng.integers(0, 2, m)
            self.target[todo] = end_effectors(q_t, self.g)[np.arange(m), side]
            d = self._distance(todo)
            ok = self._reachable(self.target[todo]) & (d > self.s.min_start_distance)
            todo = todo[~ok]
        ang = self.rng.uniform(0, 2 * np.pi, idx.size)
        self.target_vel[idx] = self.s.target_speed * np.stack([np.cos(ang), np.sin(ang)], -1)

    def _distance(self, idx=slice(None), joints: np.ndarray | None = None) -> np.ndarray:
        ee = end_effectors(self.q[idx], self.g) if joints is None else joints[:, :, 3]
        return np.linalg.norm(ee - self.target[idx, None], axis=-1).min(-1)

    def _frames(self, idx=slice(None), joints: np.ndarray | None = None) -> np.ndarray:
        """uint8 frames of the episodes ``idx`` (``joints``: their kinematics, if already known);
        noise and quantisation run in the render threads (their random draws are made here
        first, so results do not depend on thread timing)."""
        target = self.target[idx]
        if joints is None:
            joints = forward_kinematics(self.q[idx], self.g)
        noise = self._noise_windows(target.shape[0]) if self.s.noise_std > 0 else None

        def finish(y, rows):
            if noise is not None:
                y += self._noise(noise, rows)
            np.clip(y + 0.5, 0, 255, out=y)
            return y.astype(np.uint8)

        return self.renderer.render_luma(joints, target, self.render_threads, finish=finish)

    def _noise_windows(self, n: int):
        """Gaussian sensor noise. Drawing 7 M normals a step would cost more than rendering, so
        each frame takes a random window of a large pre-drawn noise field, flipped at random."""
        h = w = self.s.image_size
        if getattr(self, "_noise_field", None) is None:
            field_rng = np.random.default_rng([self._noise_seed, 1])   # its own stream: reseeding is exact
            self._noise_field = field_rng.standard_normal((64, 2 * h, 2 * w), dtype=np.float32) * np.float32(self.s.noise_std)
        f = self._noise_field
        k, r0, c0 = self.rng.integers(0, f.shape[0], n), self.rng.integers(0, h, n), self.rng.integers(0, w, n)
        return (k * f.shape[1] * f.shape[2] + r0 * f.shape[2] + c0), self.rng.random(n) < 0.5

    def _noise(self, windows, rows: slice) -> np.ndarray:
        start, flip = windows[0][rows], windows[1][rows]
        f = self._noise_field
        h = w = self.s.image_size
        out = f.reshape(-1).take(start[:, None, None] + np.arange(h)[None, :, None] * f.shape[2] + np.arange(w)[None, None, :])
        out[flip] = out[flip, :, ::-1]
        return out

    # -- API ----------------------------------------------------------------------------------
    def reset(self, mask: np.ndarray | None = None) -> np.ndarray:
        idx = np.arange(self.n) if mask is None else np.flatnonzero(mask)
        if idx.size:
            self._sample(idx)
            self.steps[idx] = 0
            self.ret[idx] = 0
            self.anchor[idx] = 0
            self.k[idx] = 0
            self.dist[idx] = self._distance(idx)
            if not self.state_obs:
                stack = self.stack.copy()
                stack[idx] = self._frames(idx)[:, None]
                self.stack = stack
        return self._state() if self.state_obs else self.stack

    def _state(self, joints: np.ndarray | None = None) -> np.ndarray:
        ee = end_effectors(self.q, self.g) if joints is None else joints[:, :, 3]
        return np.concatenate([self.q / np.pi, self.target, ee.reshape(self.n, 4)], 1).astype(np.float32)

    def step(self, action: np.ndarray):
        action = np.asarray(action)
        if action.size != self.n or action.dtype.kind not in "iu":
            raise _err(f"actions must be {self.n} integer indices (got shape {action.shape}, dtype {action.dtype}) "
                       f"(fix: an int64 array of {self.n} actions in [0, {N_ACTIONS - 1}])")
        action = action.reshape(self.n)
        if action.min() < 0 or action.max() >= N_ACTIONS:
            bad = action[(action < 0) | (action >= N_ACTIONS)][:4].tolist()
            raise _err(f"actions {bad} outside [0, {N_ACTIONS - 1}] (fix: one of the {N_ACTIONS} discrete actions)")
        moved = self.q + self.moves[action]
        self._track_lattice(action, moved)
        self.q = np.clip(moved, self.lo, self.hi)
        if self.s.target_speed > 0:
            self._move_target()
        joints = forward_kinematics(self.q, self.g)          # once per step: reward, frames, poses
        d = self._distance(joints=joints)
        if self.s.reward == "sign":
            reward = np.where(d < self.dist - 1e-6, 1.0, np.where(d > self.dist + 1e-6, -1.0, 0.0)).astype(np.float32)
        else:
            reward = ((self.dist - d) / np.float32(self.s.reward_scale)).astype(np.float32)
        self.dist = d
        self.steps += 1
        success = d < self.s.success_radius
        if self.s.success_bonus:
            reward = reward + np.float32(self.s.success_bonus) * success
        if self.s.step_cost:
            reward = reward - np.float32(self.s.step_cost)
        self.ret += reward
        terminated = success | (self.ret < -1) if self.s.early_end else success.copy()
        truncated = ~terminated & (self.steps >= self.s.max_steps)
        info = {"success": success, "distance": d, "pose": self.pose_vector(joints)}
        if self.state_obs:
            return self._state(joints), reward, terminated, truncated, info
        stack = np.empty_like(self.stack)
        stack[:, :-1] = self.stack[:, 1:]
        stack[:, -1] = self._frames(joints=joints)
        self.stack = stack
        return stack, reward, terminated, truncated, info

    def _track_lattice(self, action: np.ndarray, moved: np.ndarray) -> None:
        """Update each env's (anchor, steps) for the joint its action moves: a move the limits clip
        re-anchors that joint at the limit, any other changes its step count by the move's sign."""
        rows, joint, sign = np.arange(self.n), action // 3, action % 3 - 1
        m = moved[rows, joint]
        low, high = m < self.lo[joint], m > self.hi[joint]
        self.anchor[rows, joint] = np.where(low, 1, np.where(high, 2, self.anchor[rows, joint]))
        self.k[rows, joint] = np.where(low | high, 0, self.k[rows, joint] + sign)

    def discrete_state(self) -> np.ndarray:
        """(N, 6) int64, one hashable row per env: the joint angles exactly, as (anchor, steps) per
        joint. Every move is +-dtheta on one joint or a clip to a limit, so the angles stay on the
        lattice of their anchor and two visits to one joint state give equal rows, which float
        angles (summed in float32) would not always do. The evaluation's ``loop_rate`` reads it."""
        return np.concatenate([self.anchor, self.k], 1)

    def _move_target(self) -> None:
        """Constant-speed drift that turns back where the target would leave the reachable set."""
        turn = self.rng.normal(0, 0.3, self.n)
        c, s = np.cos(turn), np.sin(turn)
        v = self.target_vel
        self.target_vel = np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], -1).astype(np.float32)
        nxt = self.target + self.target_vel
        ok = self._reachable(nxt)
        self.target = np.where(ok[:, None], nxt, self.target)
        self.target_vel[~ok] *= -1

    # -- recording ----------------------------------------------------------------------------
    camera_topic = "/arm/camera"
    pose_size = 18

    @staticmethod
    def camera_frame(row: np.ndarray) -> np.ndarray:
        """The image to record from one env's observation: the newest of the stacked frames."""
        return row[-1]

    def pose_vector(self, joints: np.ndarray | None = None) -> np.ndarray:
        """(N, 18): joints of both arms (2 x 4 points x 2) then the target (2), for recording."""
        j = (forward_kinematics(self.q, self.g) if joints is None else joints).reshape(self.n, 16)
        return np.concatenate([j, self.target], 1)

    @staticmethod
    def pose_topics(pose: np.ndarray) -> dict[str, np.ndarray]:
        """Topic -> points (K, 3) in the world plane z = 0, from one ``pose_vector`` row."""
        p = np.asarray(pose, np.float32)
        z = lambda a: np.concatenate([a, np.zeros((len(a), 1), np.float32)], 1)  # noqa: E731
        j = p[:16].reshape(2, 4, 2)
        return {"/arm/left/joints": z(j[0]), "/arm/right/joints": z(j[1]), "/arm/target": z(p[16:18][None])}

    def render_rgb(self, idx: int = 0) -> np.ndarray:
        """The seed's 320x520 RGB view of one episode."""
        j = forward_kinematics(self.q[idx:idx + 1], self.g)
        return self.renderer.render_rgb(j, self.target[idx:idx + 1])[0]

    def describe(self) -> dict:
        return asdict(self.s)


class ArmReachEnv(gym.Env):
    """``uwrl/ArmReach-v0``: one arm. ``gymnasium.make("uwrl/ArmReach-v0", variant="B")``;
    any ``ArmReachSettings`` field may be passed too."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(self, variant: str = "A", render_mode: str | None = None, **settings):
        if variant not in ARM_REACH_VARIANTS:
            raise ValueError(f"unknown ArmReach variant '{variant}'; known: {', '.join(ARM_REACH_VARIANTS)}")
        from uwrl.sim.arm2d import ArmSimSettings, make_arm2d

        # the registry's builders, as `make train` builds the task (one env)
        self.core = make_arm_reach(ArmReachSettings(**{**ARM_REACH_VARIANTS[variant], **settings}),
                                   make_arm2d(ArmSimSettings()), 1, 0)
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        obs = self.core.reset()
        return obs[0].copy(), {"distance": float(self.core.dist[0])}

    def step(self, action):
        obs, r, term, trunc, info = self.core.step(discrete_action(action, N_ACTIONS, "arm_reach"))
        return (obs[0].copy(), float(r[0]), bool(term[0]), bool(trunc[0]),
                {"success": bool(info["success"][0]), "distance": float(info["distance"][0])})

    def render(self):
        return self.core.render_rgb(0) if self.render_mode == "rgb_array" else None


@TASKS.register("arm_reach", schema=ArmReachSettings)
def make_arm_reach(task_cfg: ArmReachSettings, sim: ArmGeometry, num_envs: int, seed: int, threads: int = 1) -> ArmReachBatch:
    fields = ArmReachSettings.__dataclass_fields__
    settings = ArmReachSettings(**{f: getattr(task_cfg, f) for f in fields if hasattr(task_cfg, f)})
    return ArmReachBatch(num_envs, settings, sim, seed=seed, render_threads=threads)
