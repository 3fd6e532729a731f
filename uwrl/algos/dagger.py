"""``algo=dagger``: teacher-student distillation (Ross et al. 2011, DAgger). A privileged expert
(``algo.expert``, e.g. ``arm_planner``) labels every observation the student's own rollouts
visit; the student, which sees only the task's observation (pixels), is trained by supervised
minibatch steps on a bounded replay of labelled observations. ``trainer=distill`` drives it.

Labels: for a discrete action set, the SET of optimal actions (several are often equally
optimal; a one-hot label of one of them would make the student's targets contradict each
other), with the loss ``-log sum_{a in set} p(a)``: all probability mass on the set, however it
is spread inside. For continuous actions, the expert's action with a squared error. Acting is
greedy (argmax, or the network's output clipped to the bounds).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from uwrl.algos.networks import build_q_network, gradient_step
from uwrl.registry import ALGOS
from uwrl.checks import require
from dataclasses import dataclass, field
from typing import Any


@dataclass
class DAggerConfig:
    """Teacher-student distillation (uwrl.algos.dagger): the student sees the task's observation only."""
    expert: str = "arm_planner"           # a privileged algo (labels on the true state)
    expert_settings: dict[str, Any] = field(default_factory=dict)   # keys of the expert's own algo config
    network: str = "arm_cnn"              # arm_cnn | arm_cnn_s4 | nature_cnn | mlp
    hidden: int = 256                     # the head's hidden width
    frames: int = 1                       # newest stacked frames the student reads (0 = all)
    lr: float = 1e-3
    batch_size: int = 64
    buffer_size: int = 100_000            # labelled observations kept (uint8)
    learning_starts: int = 2_000          # frames labelled before the first update
    updates_per_frame: float = 0.25
    beta_start: float = 1.0               # probability the env runs the expert's action ...
    beta_end: float = 0.0                 # ... annealed linearly to this ...
    beta_frames: int = 100_000            # ... over these frames
    max_grad_norm: float = 10.0
    bf16: bool = False
    channels_last: bool = False

    def __post_init__(self) -> None:
        require(self.lr > 0 and self.batch_size > 0 and self.buffer_size > 0, "algo.lr, batch_size and buffer_size must be > 0")
        require(self.updates_per_frame > 0 and self.frames >= 0 and self.hidden > 0,
               "algo: updates_per_frame and hidden must be > 0, frames >= 0")
        require(0 <= self.beta_end <= 1 and 0 <= self.beta_start <= 1 and self.beta_frames > 0,
               "algo: beta_start and beta_end must be in [0, 1], beta_frames > 0")


def set_loss(logits: torch.Tensor, optimal: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ``-log sum_{a in optimal} softmax(logits)_a``; ``optimal`` (B, A) bool."""
    inside = logits.masked_fill(~optimal, float("-inf")).logsumexp(-1)
    return (logits.logsumexp(-1) - inside).mean()


def action_loss(out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Continuous actions: mean squared error to the expert's action."""
    return ((out - target) ** 2).sum(-1).mean()


class LabelledFrames:
    """A ring of ``capacity`` (observation, label) pairs: uint8 observations as they are, labels
    as bool sets (discrete) or float32 actions. Zeros map lazily: memory grows as it fills."""

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], obs_dtype, label_shape: tuple[int, ...],
                 label_dtype, seed: int = 0):
        self.capacity = int(capacity)
        self.obs = np.zeros((self.capacity, *obs_shape), obs_dtype)
        self.label = np.zeros((self.capacity, *label_shape), label_dtype)
        self.added = 0
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    def extend(self, obs: np.ndarray, label: np.ndarray) -> None:
        i = (self.added + np.arange(len(obs))) % self.capacity
        self.obs[i], self.label[i] = obs, label
        self.added += len(obs)

    def sample(self, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        idx = self.rng.integers(0, len(self), n)
        return torch.from_numpy(self.obs[idx]), torch.from_numpy(self.label[idx])

    def dumps(self, path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        m = len(self)
        np.save(path / "obs.npy", self.obs[:m])
        np.save(path / "label.npy", self.label[:m])
        (path / "meta.json").write_text(json.dumps({"added": self.added, "capacity": self.capacity}))

    def loads(self, path) -> None:
        path = Path(path)
        meta = json.loads((path / "meta.json").read_text())
        if meta["capacity"] != self.capacity:
            raise ValueError(f"{path}: a replay of capacity {meta['capacity']}, this run has {self.capacity} "
                             f"(fix: resume with the run's own algo.buffer_size)")
        obs, label = np.load(path / "obs.npy"), np.load(path / "label.npy")
        self.obs[:len(obs)], self.label[:len(label)] = obs, label
        self.added = int(meta["added"])


@ALGOS.register("dagger", schema=DAggerConfig, trainer="distill")
class DAgger:
    """Student network sized from ``env``'s specs; the expert is the registered algo
    ``cfg.expert`` with ``cfg.expert_settings`` over its own config's defaults."""


    def __init__(self, cfg, env):
        self.cfg = cfg
        self.obs_key = env.obs_key
        ospec = env.observation_spec[self.obs_key]
        shape = tuple(ospec.shape[1:])
        self.frames = cfg.frames if cfg.frames and len(shape) == 3 else (shape[0] if len(shape) == 3 else 0)
        if len(shape) == 3 and self.frames > shape[0]:
            raise ValueError(f"algo.frames={cfg.frames} but the observation stacks {shape[0]} frames (fix: algo.frames<={shape[0]})")
        in_shape = (self.frames, *shape[1:]) if len(shape) == 3 else shape
        spec = env.action_spec[0] if env.batch_size else env.action_spec
        self.discrete = hasattr(spec.space, "n")
        if self.discrete:
            self.n_out, label_shape, label_dtype = int(spec.space.n), (int(spec.space.n),), np.bool_
        else:
            self.low, self.high = spec.space.low.float(), spec.space.high.float()
            self.n_out, label_shape, label_dtype = int(np.prod(spec.shape)), tuple(spec.shape), np.float32
        high = float(ospec.space.high.max()) if ospec.dtype.is_floating_point and hasattr(ospec.space, "high") else 1.0
        # float images (a depth map in m) enter in [0, 1] of the spec's bound, as DQN's (algo.init_from moves weights between them)
        scale = 1.0 / high if ospec.dtype.is_floating_point and len(shape) == 3 and 0 < high < float("inf") else 1.0
        self.net = build_q_network(cfg.network, in_shape, self.n_out, dueling=False, bf16=cfg.bf16,
                                   channels_last=cfg.channels_last, hidden=cfg.hidden, obs_scale=scale)
        self.optim = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        np_dtype = torch.empty((), dtype=ospec.dtype).numpy().dtype
        seed = int(torch.randint(0, 2**31 - 1, ()).item())
        self.buffer = LabelledFrames(cfg.buffer_size, in_shape, np_dtype, label_shape, label_dtype, seed)
        self.rng = np.random.default_rng(seed + 1)            # who acts: expert or student
        if cfg.expert not in ALGOS or ALGOS.entry(cfg.expert).info.get("trainer") != "evaluate":
            raise ValueError(f"algo.expert={cfg.expert} is not an expert algo (fix: algo.expert=arm_planner)")
        settings = ALGOS.entry(cfg.expert).node_schema()(**dict(cfg.expert_settings))
        self.expert = ALGOS.get(cfg.expert)(settings, None)
        if not hasattr(self.expert, "attach_core"):
            raise ValueError(f"algo.expert={cfg.expert} reads no true state (fix: a privileged expert, e.g. arm_planner)")
        self.updates = 0

    # -- the expert ----------------------------------------------------------------------------
    def attach_expert(self, core) -> None:
        """The expert reads the training core (not named ``attach_core``: the student's evaluation needs no expert)."""
        self.expert.attach_core(core)

    def labels(self, core) -> np.ndarray:
        """The expert's label of every env's current state: optimal-action set or action."""
        if hasattr(self.expert, "labels"):
            return self.expert.labels(core)
        a = self.expert.act_greedy(None)[0].numpy()
        return np.eye(self.n_out, dtype=bool)[a] if self.discrete else a.astype(np.float32)

    def expert_action(self, labels: np.ndarray, core) -> np.ndarray:
        if hasattr(self.expert, "action_from_labels"):
            return self.expert.action_from_labels(labels, core)
        return labels.argmax(1) if self.discrete else labels

    def beta(self, frames: int) -> float:
        """Probability that the env runs the expert's action, linear over ``beta_frames``."""
        f = min(1.0, frames / self.cfg.beta_frames)
        return self.cfg.beta_start + f * (self.cfg.beta_end - self.cfg.beta_start)

    # -- the student ---------------------------------------------------------------------------
    def student_input(self, obs):
        """The newest ``frames`` of a frame stack (what the student reads)."""
        return obs[:, -self.frames:] if self.frames else obs

    def observe(self, obs: np.ndarray, labels: np.ndarray) -> None:
        self.buffer.extend(self.student_input(obs), labels)

    def loss(self, out: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return set_loss(out, labels) if self.discrete else action_loss(out, labels)

    def update(self) -> dict[str, float]:
        x, labels = self.buffer.sample(self.cfg.batch_size)
        out = self.net(x)
        loss = self.loss(out, labels)
        grad = gradient_step(loss, self.optim, self.net.parameters(), self.cfg.max_grad_norm,
                             f"DAgger update {self.updates}", "fix: lower algo.lr")
        self.updates += 1
        row = {"train/loss": loss.item(), "train/grad_norm": grad}
        if self.discrete:       # how often the student's own choice is one of the expert's
            row["train/label_accuracy"] = labels.gather(1, out.argmax(1, keepdim=True)).float().mean().item()
        return row

    @torch.no_grad()
    def act_greedy(self, obs) -> tuple[torch.Tensor, None]:
        x = obs[self.obs_key] if isinstance(obs, dict) else obs
        out = self.net(self.student_input(torch.as_tensor(x)))
        return (out.argmax(-1), None) if self.discrete else (torch.clamp(out.reshape(-1, *self.low.shape), self.low, self.high), None)

    def state_dict(self) -> dict:
        return {"net": self.net.state_dict(), "optim": self.optim.state_dict(), "updates": self.updates,
                "rng": self.rng.bit_generator.state, "buffer_rng": self.buffer.rng.bit_generator.state}

    def load_state_dict(self, sd: dict) -> None:
        self.net.load_state_dict(sd["net"])
        self.optim.load_state_dict(sd["optim"])
        self.updates = sd["updates"]
        self.rng.bit_generator.state = sd["rng"]
        self.buffer.rng.bit_generator.state = sd["buffer_rng"]
