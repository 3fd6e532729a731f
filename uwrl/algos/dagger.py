"""``algo=dagger``: teacher-student distillation (Ross et al. 2011, DAgger). A privileged expert
(``algo.expert``, e.g. ``arm_planner``) labels every observation the student's own rollouts
visit; the student, which sees only the task's observation (pixels), is trained by supervised
minibatch steps on a bounded replay of labelled observations. ``trainer=distill`` drives it.

Labels: for a discrete action set, the SET of optimal actions (several are often equally
optimal; a one-hot label of one of them would make the student's targets contradict each
other), with the loss ``-log sum_{a in set} p(a)``: all probability mass on the set, however it
is spread inside. ``label=cost`` (an expert with ``costs``, e.g. the arm planner) labels every
action instead, with the distribution ``softmax(-(steps after the action) / temperature)``
over the actions the expert would ever take and a cross-entropy loss (AggreVaTe's cost-to-go
labels, Ross & Bagnell 2014): a student unsure of the state then prefers a move that is
nearly optimal over one that ends the episode. For continuous actions, the expert's action with
a squared error. ``aux_weight`` > 0 adds a regression of the expert's privileged state
(``privileged_state``: where the end effectors and the target are) from the student's torso,
which teaches the torso to locate what the actions depend on. Acting is greedy (argmax, or the
network's output clipped to the bounds).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from uwrl.algos.augment import add_noise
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
    label: str = "set"                    # set: the optimal set | cost: a distribution over the expert's costs
    temperature: float = 1.0              # label=cost: steps of extra cost that divide a label's weight by e
    lowest_credit: bool = False           # label=cost: costs as if no farther step were left (arm planner)
    monotone: bool = False                # label=cost: the plan that never steps farther, where one exists (arm planner)
    aux_weight: float = 0.0               # weight of the privileged-state regression (0 = none)
    lr: float = 1e-3
    lr_end: float = 0.0                   # lr falls linearly to this over lr_decay_frames ...
    lr_decay_frames: int = 0              # ... (0 = a constant lr)
    batch_size: int = 64
    buffer_size: int = 100_000            # labelled observations kept (uint8)
    learning_starts: int = 2_000          # frames labelled before the first update
    updates_per_frame: float = 0.25
    beta_start: float = 1.0               # probability the env runs the expert's action ...
    beta_end: float = 0.0                 # ... annealed linearly to this ...
    beta_frames: int = 100_000            # ... over these frames
    # augmentation of the learner's batch (the task's frames are untouched): noise adds Gaussian
    # noise of augment_std grey levels to uint8 frames, so a noise-free task's student sees the
    # variation a noisy one gets for free
    augment: str = "none"                 # none | noise
    augment_std: float = 20.0
    max_grad_norm: float = 10.0
    bf16: bool = False
    channels_last: bool = False

    def __post_init__(self) -> None:
        require(self.lr > 0 and self.batch_size > 0 and self.buffer_size > 0, "algo.lr, batch_size and buffer_size must be > 0")
        require(self.updates_per_frame > 0 and self.frames >= 0 and self.hidden > 0,
               "algo: updates_per_frame and hidden must be > 0, frames >= 0")
        require(0 <= self.beta_end <= 1 and 0 <= self.beta_start <= 1 and self.beta_frames > 0,
               "algo: beta_start and beta_end must be in [0, 1], beta_frames > 0")
        require(self.label in ("set", "cost"), f"algo.label must be set or cost (got {self.label!r}) (fix: algo.label=set)")
        require(self.augment in ("none", "noise") and self.augment_std >= 0,
                f"algo.augment must be none or noise, augment_std >= 0 (got {self.augment}, {self.augment_std}) (fix: algo.augment=none)")
        require(not (self.lowest_credit and self.monotone),
                "algo.lowest_credit and algo.monotone are two plans for the labels; pick one (fix: algo.lowest_credit=false)")
        require(self.temperature > 0 and self.aux_weight >= 0 and self.lr_end >= 0 and self.lr_decay_frames >= 0,
                "algo: temperature must be > 0; aux_weight, lr_end and lr_decay_frames >= 0")


def set_loss(logits: torch.Tensor, optimal: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ``-log sum_{a in optimal} softmax(logits)_a``; ``optimal`` (B, A) bool."""
    inside = logits.masked_fill(~optimal, float("-inf")).logsumexp(-1)
    return (logits.logsumexp(-1) - inside).mean()


def soft_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Cross-entropy to the label distribution ``target`` (B, A)."""
    return -(target * logits.log_softmax(-1)).sum(-1).mean()


def cost_labels(cost: np.ndarray, temperature: float) -> np.ndarray:
    """(n, A) float32 distribution ``softmax(-cost / temperature)``; ``inf`` costs get 0."""
    rel = cost - cost.min(1, keepdims=True)
    w = np.exp(-np.where(np.isfinite(rel), rel, np.inf) / temperature)
    return (w / w.sum(1, keepdims=True)).astype(np.float32)


def action_loss(out: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Continuous actions: mean squared error to the expert's action."""
    return ((out - target) ** 2).sum(-1).mean()


AUX_UNIT = 0.1    # m: the privileged-state regression's unit, about the precision the arm task needs
                  # (success radius 0.15 m; one joint-3 step moves the end effector 0.05 m)


class LabelledFrames:
    """A ring of ``capacity`` (observation, label) pairs: uint8 observations as they are, labels
    as bool sets (discrete), float32 label distributions or actions, each followed by the
    privileged state when one is regressed. Zeros map lazily: memory grows as it fills."""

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
        if cfg.expert not in ALGOS or ALGOS.entry(cfg.expert).info.get("trainer") != "evaluate":
            raise ValueError(f"algo.expert={cfg.expert} is not an expert algo (fix: algo.expert=arm_planner)")
        settings = ALGOS.entry(cfg.expert).node_schema()(**dict(cfg.expert_settings))
        self.expert = ALGOS.get(cfg.expert)(settings, None)
        if not hasattr(self.expert, "attach_core"):
            raise ValueError(f"algo.expert={cfg.expert} reads no true state (fix: a privileged expert, e.g. arm_planner)")
        if cfg.label == "cost" and not (self.discrete and hasattr(self.expert, "costs")):
            raise ValueError(f"algo.label=cost needs discrete actions and an expert with costs (algo.expert={cfg.expert}) "
                             f"(fix: algo.label=set)")
        self.aux_size = int(getattr(self.expert, "privileged_size", 0)) if cfg.aux_weight > 0 else 0
        if cfg.aux_weight > 0 and not self.aux_size:
            raise ValueError(f"algo.aux_weight={cfg.aux_weight} but algo.expert={cfg.expert} gives no privileged state "
                             f"(fix: algo.aux_weight=0)")
        if self.discrete:
            self.n_out = int(spec.space.n)
            plain = cfg.label == "set" and not self.aux_size        # a bool set per frame
            label_shape, label_dtype = (self.n_out + self.aux_size,), (np.bool_ if plain else np.float32)
        else:
            self.low, self.high = spec.space.low.float(), spec.space.high.float()
            self.n_out = int(np.prod(spec.shape))
            label_shape, label_dtype = (self.n_out + self.aux_size,), np.float32
        high = float(ospec.space.high.max()) if ospec.dtype.is_floating_point and hasattr(ospec.space, "high") else 1.0
        # float images (a depth map in m) enter in [0, 1] of the spec's bound, as DQN's (algo.init_from moves weights between them)
        scale = 1.0 / high if ospec.dtype.is_floating_point and len(shape) == 3 and 0 < high < float("inf") else 1.0
        self.net = build_q_network(cfg.network, in_shape, self.n_out, dueling=False, bf16=cfg.bf16,
                                   channels_last=cfg.channels_last, hidden=cfg.hidden, obs_scale=scale)
        params = list(self.net.parameters())
        if self.aux_size:     # a linear read-out of the torso: the features must hold the positions
            self.aux_head = torch.nn.Linear(self.net.torso.out_dim, self.aux_size)
            params += list(self.aux_head.parameters())
        self.optim = torch.optim.Adam(params, lr=cfg.lr)
        self.params = params
        np_dtype = torch.empty((), dtype=ospec.dtype).numpy().dtype
        if cfg.augment == "noise" and np_dtype != np.uint8:
            raise ValueError(f"algo.augment=noise adds grey levels to uint8 frames; {self.obs_key} is {np_dtype} "
                             f"(fix: algo.augment=none)")
        seed = int(torch.randint(0, 2**31 - 1, ()).item())
        self.buffer = LabelledFrames(cfg.buffer_size, in_shape, np_dtype, label_shape, label_dtype, seed)
        self.rng = np.random.default_rng(seed + 1)            # who acts: expert or student
        self.updates = 0

    # -- the expert ----------------------------------------------------------------------------
    def attach_expert(self, core) -> None:
        """The expert reads the training core (not named ``attach_core``: the student's evaluation needs no expert)."""
        self.expert.attach_core(core)

    def labels(self, core) -> np.ndarray:
        """The expert's label of every env's current state: optimal-action set, cost distribution
        or action, followed by the privileged state when ``aux_weight`` > 0."""
        if self.cfg.label == "cost":
            plan = {k: True for k in ("lowest_credit", "monotone") if getattr(self.cfg, k)}
            lab = cost_labels(self.expert.costs(core, **plan)[1], self.cfg.temperature)
        elif hasattr(self.expert, "labels"):
            lab = self.expert.labels(core)
        else:
            a = self.expert.act_greedy(None)[0].numpy()
            lab = np.eye(self.n_out, dtype=bool)[a] if self.discrete else a.astype(np.float32)
        if self.aux_size:
            lab = np.concatenate([lab.astype(np.float32), self.expert.privileged_state(core)], 1)
        return lab

    def optimal(self, labels: np.ndarray) -> np.ndarray:
        """(n, A) bool: the expert's optimal set inside labels (discrete actions)."""
        lab = labels[:, :self.n_out]
        return lab if lab.dtype == np.bool_ else lab >= lab.max(1, keepdims=True) - 1e-6

    def expert_action(self, labels: np.ndarray, core) -> np.ndarray:
        if self.discrete:
            optimal = self.optimal(labels)
            if hasattr(self.expert, "action_from_labels"):
                return self.expert.action_from_labels(optimal, core)
            return optimal.argmax(1)
        if hasattr(self.expert, "action_from_labels"):
            return self.expert.action_from_labels(labels[:, :self.n_out], core)
        return labels[:, :self.n_out]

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
        if not self.discrete:
            return action_loss(out, labels)
        if self.cfg.label == "cost":
            return soft_loss(out, labels)
        return set_loss(out, labels > 0 if labels.dtype != torch.bool else labels)

    def lr(self, frames: int | None) -> float:
        """The learning rate at ``frames`` (linear decay over ``lr_decay_frames``, then ``lr_end``)."""
        c = self.cfg
        if not c.lr_decay_frames or frames is None:
            return c.lr
        return c.lr + min(1.0, frames / c.lr_decay_frames) * (c.lr_end - c.lr)

    def update(self, frames: int | None = None) -> dict[str, float]:
        x, labels = self.buffer.sample(self.cfg.batch_size)
        if self.cfg.augment == "noise":
            x = add_noise(x, self.cfg.augment_std)
        lr = self.lr(frames)
        for g in self.optim.param_groups:
            g["lr"] = lr
        out, feats = self.net(x, with_features=True)
        lab = labels[:, :self.n_out]
        loss = self.loss(out, lab)
        row = {}
        if self.aux_size:
            aux = torch.nn.functional.smooth_l1_loss(self.aux_head(feats) / AUX_UNIT, labels[:, self.n_out:] / AUX_UNIT)
            row["train/aux_loss"] = aux.item()
            loss = loss + self.cfg.aux_weight * aux
        grad = gradient_step(loss, self.optim, self.params, self.cfg.max_grad_norm,
                             f"DAgger update {self.updates}", "fix: lower algo.lr")
        self.updates += 1
        row.update({"train/loss": loss.item(), "train/grad_norm": grad})
        if self.discrete:       # how often the student's own choice is one of the expert's
            best = lab if lab.dtype == torch.bool else lab >= lab.max(1, keepdim=True).values - 1e-6
            row["train/label_accuracy"] = best.gather(1, out.argmax(1, keepdim=True)).float().mean().item()
        if self.cfg.lr_decay_frames:
            row["train/lr"] = lr
        return row

    @torch.no_grad()
    def act_greedy(self, obs) -> tuple[torch.Tensor, None]:
        x = obs[self.obs_key] if isinstance(obs, dict) else obs
        out = self.net(self.student_input(torch.as_tensor(x)))
        return (out.argmax(-1), None) if self.discrete else (torch.clamp(out.reshape(-1, *self.low.shape), self.low, self.high), None)

    def state_dict(self) -> dict:
        aux = {"aux_head": self.aux_head.state_dict()} if self.aux_size else {}
        return {**aux, "net": self.net.state_dict(), "optim": self.optim.state_dict(), "updates": self.updates,
                "rng": self.rng.bit_generator.state, "buffer_rng": self.buffer.rng.bit_generator.state}

    def load_state_dict(self, sd: dict) -> None:
        self.net.load_state_dict(sd["net"])
        if self.aux_size:
            self.aux_head.load_state_dict(sd["aux_head"])
        self.optim.load_state_dict(sd["optim"])
        self.updates = sd["updates"]
        self.rng.bit_generator.state = sd["rng"]
        self.buffer.rng.bit_generator.state = sd["buffer_rng"]
