"""DQN on TorchRL: QValueActor + EGreedyModule for acting, DQNLoss (double / dueling switches),
hard or soft target updates, a uniform replay buffer (TorchRL's, or ``algo.replay=compact``:
uwrl.algos.replay, each frame once, depth in 16 bits), optionally n-step returns
(``algo.n_step``) and DrQ's random shift of the sampled images (``algo.augment=shift``). The
networks run on the root config's ``device``; the envs and the replay buffer stay on the CPU and
each sampled batch moves to the device in :meth:`DQN.update`. The off-policy trainer drives it."""
from __future__ import annotations

import sys

import torch
from tensordict.nn import TensorDictSequential
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from uwrl.algos.augment import random_shift
from uwrl.algos.networks import build_q_network, gradient_step
from uwrl.algos.replay import CompactReplay, NStepReturns
from uwrl.registry import ALGOS
from uwrl.checks import require
from dataclasses import dataclass
from typing import Optional


@dataclass
class DQNConfig:
    network: str = "nature_cnn"           # nature_cnn | ctrlnet | mlp
    obs_key: Optional[str] = None         # the observation the network reads; null = the env's (e.g. depth)
    double: bool = True
    dueling: bool = False
    hidden: int = 512                     # width of the Q-head's hidden layer (each dueling stream's); Nature DQN: 512
    gamma: float = 0.99
    lr: float = 1e-4
    adam_eps: float = 1.5e-4
    batch_size: int = 32
    buffer_size: int = 100_000
    replay: str = "tensordict"            # tensordict (TorchRL's) | compact (each frame once, depth as uint16 mm)
    learning_starts: int = 5_000          # frames collected before learning
    warmup: str = "random"                # who collects them: random (uniform actions) | policy (with its epsilon: a pre-trained start)
    updates_per_frame: float = 0.25       # gradient steps per environment frame (SB3 train_freq 4 = 0.25)
    target_update: str = "hard"           # hard | soft
    target_update_every: int = 2_000      # gradient steps between hard copies
    tau: float = 0.005                    # soft update rate
    eps_start: float = 1.0
    eps_end: float = 0.1
    eps_frames: int = 100_000             # frames over which epsilon anneals linearly
    loss: str = "smooth_l1"               # l2 | smooth_l1
    max_grad_norm: float = 10.0
    bf16: bool = False                    # bfloat16 autocast for the network passes
    channels_last: bool = False
    n_step: int = 1                       # steps of discounted reward before the bootstrap (γ^n); 1 = one-step DQN
    augment: str = "none"                 # none | shift: DrQ's random shift of sampled images (obs and next obs)
    shift_pad: int = 4                    # px of replicate padding the shift crops back from (DrQ: 4 at 84x84)

    def __post_init__(self) -> None:
        require(self.replay in ("tensordict", "compact"), f"algo.replay must be tensordict or compact (got {self.replay})")
        require(self.target_update in ("hard", "soft"), f"algo.target_update must be hard or soft (got {self.target_update})")
        require(self.loss in ("l2", "smooth_l1"), f"algo.loss must be l2 or smooth_l1 (got {self.loss})")
        require(0 < self.gamma <= 1, f"algo.gamma must be in (0, 1] (got {self.gamma})")
        require(isinstance(self.hidden, int) and self.hidden >= 1, f"algo.hidden must be an integer >= 1 (got {self.hidden})")
        require(self.lr > 0 and self.batch_size > 0 and self.buffer_size > 0, "algo.lr, batch_size and buffer_size must be > 0")
        require(0 <= self.eps_end <= self.eps_start <= 1, "algo: need 0 <= eps_end <= eps_start <= 1")
        require(self.updates_per_frame > 0, "algo.updates_per_frame must be > 0")
        require(0 < self.tau <= 1, "algo.tau must be in (0, 1]")
        require(isinstance(self.n_step, int) and self.n_step >= 1, f"algo.n_step must be an integer >= 1 (got {self.n_step})")
        require(self.n_step == 1 or self.replay == "tensordict",
                f"algo.n_step={self.n_step} needs algo.replay=tensordict (the compact buffer stores one-step transitions)")
        require(self.warmup in ("random", "policy"), f"algo.warmup must be random or policy (got {self.warmup})")
        require(self.augment in ("none", "shift"), f"algo.augment must be none or shift (got {self.augment})")
        require(self.shift_pad >= 1, f"algo.shift_pad must be >= 1 px (got {self.shift_pad})")


@ALGOS.register("dqn", schema=DQNConfig, trainer="offpolicy", device=True)
class DQN:
    """Network sized from ``env``'s specs; ``cfg`` is an ``algo`` config (uwrl.config.DQNConfig);
    ``device`` where the networks run (uwrl.device.resolve_device; None = the CPU)."""


    def __init__(self, cfg, env, device=None):
        self.cfg = cfg
        self.device = torch.device("cpu") if device is None else torch.device(device)
        on_cpu = self.device.type == "cpu"
        self.obs_key = obs_key = cfg.obs_key or env.obs_key
        if obs_key not in env.observation_spec.keys():
            raise ValueError(f"algo.obs_key={obs_key} is not an observation of this env ({', '.join(sorted(map(str, env.observation_spec.keys())))}) "
                           f"(fix: algo.obs_key=<one of them>, or task.observation=both for rgb and depth)")
        ospec = env.observation_spec[obs_key]
        obs_shape = tuple(ospec.shape[1:])
        n_actions = int(env.action_spec.space.n)
        high = float(ospec.space.high.max()) if ospec.dtype.is_floating_point and hasattr(ospec.space, "high") else 1.0
        # float images (a depth map in m) enter the network in [0, 1]: divided by the spec's bound (the far plane)
        scale = 1.0 / high if ospec.dtype.is_floating_point and len(obs_shape) == 3 and 0 < high < float("inf") else 1.0
        self.qnet = build_q_network(cfg.network, obs_shape, n_actions, cfg.dueling, cfg.bf16, cfg.channels_last, scale,
                                    hidden=cfg.hidden)
        spec = env.action_spec[0] if env.batch_size else env.action_spec
        if not on_cpu:                    # before the loss copies the target parameters
            self.qnet.to(self.device)
            spec = spec.to(self.device)
        self.actor = QValueActor(self.qnet, in_keys=[obs_key], spec=spec)
        self.egreedy = EGreedyModule(spec, eps_init=cfg.eps_start, eps_end=cfg.eps_end,
                                     annealing_num_steps=cfg.eps_frames)
        self.policy = TensorDictSequential(self.actor, self.egreedy)
        self.loss = DQNLoss(self.actor, loss_function=cfg.loss, delay_value=True,
                            double_dqn=cfg.double, action_space=spec)
        self.loss.make_value_estimator(gamma=cfg.gamma)
        self.target = (HardUpdate(self.loss, value_network_update_interval=cfg.target_update_every)
                       if cfg.target_update == "hard" else SoftUpdate(self.loss, tau=cfg.tau))
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr, eps=cfg.adam_eps, fused=True)
        if cfg.replay == "compact":
            self.buffer = CompactReplay(obs_key, obs_shape, ospec.dtype, high, cfg.buffer_size, cfg.batch_size,
                                        n_envs=int(env.batch_size[0]) if env.batch_size else 1, seed=int(torch.randint(0, 2**31 - 1, ()).item()))
            print(f"uwrl: compact replay of {cfg.buffer_size} {obs_key} frames {obs_shape} as {self.buffer.store.__name__}: "
                  f"{self.buffer.nbytes / 1e9:.2f} GB when full", file=sys.stderr)
        else:
            self.buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(cfg.buffer_size),
                                                 sampler=RandomSampler(), batch_size=cfg.batch_size)
        self.nstep = NStepReturns(cfg.n_step, cfg.gamma, obs_key) if cfg.n_step > 1 else None
        self.shift = None
        if cfg.augment == "shift":
            if len(obs_shape) != 3:
                raise ValueError(f"algo.augment=shift shifts images; {obs_key} has shape {obs_shape} (fix: algo.augment=none)")
            self.shift = torch.Generator().manual_seed(int(torch.randint(0, 2**31 - 1, ()).item()))
        self.updates = 0

    @property
    def collector_kwargs(self) -> dict:
        """The TorchRL collector's devices: the policy on ours, env and collected batches on the CPU."""
        return {} if self.device.type == "cpu" else {"policy_device": self.device, "env_device": "cpu",
                                                     "storing_device": "cpu"}

    @property
    def epsilon(self) -> float:
        return float(self.egreedy.eps)

    def observe(self, batch) -> None:
        """Store a collected batch (env-major, time-minor) and anneal epsilon by its frames."""
        if isinstance(self.buffer, CompactReplay):
            self.buffer.extend(batch)
        elif self.nstep is not None:
            done = self.nstep(batch)
            if done is not None and done.numel():
                self.buffer.extend(done)
        else:
            flat = batch.reshape(-1)
            self.buffer.extend(flat.exclude("collector") if "collector" in flat.keys() else flat)
        self.egreedy.step(batch.numel())

    def update(self) -> dict[str, float]:
        sample = self.buffer.sample()
        if self.device.type != "cpu":
            sample = sample.to(self.device, non_blocking=True)
        if self.shift is not None:      # each sample its own shift, obs and next obs independently (DrQ)
            pad, k = self.cfg.shift_pad, self.obs_key
            sample.set(k, random_shift(sample[k], pad, self.shift))
            sample.set(("next", k), random_shift(sample["next", k], pad, self.shift))
        out = self.loss(sample)
        loss = out["loss"]
        grad = gradient_step(loss, self.optim, self.loss.parameters(), self.cfg.max_grad_norm,
                             f"DQN update {self.updates}", "fix: lower algo.lr or check the rewards")
        self.target.step()
        self.updates += 1
        return {"train/loss": loss.item(), "train/grad_norm": grad}

    @torch.no_grad()
    def act_greedy(self, obs) -> tuple[torch.Tensor, torch.Tensor]:
        x = obs[self.obs_key] if isinstance(obs, dict) else obs
        if self.device.type != "cpu":
            q = self.qnet(x.to(self.device)).cpu()
        else:
            q = self.qnet(x)
        return q.argmax(-1), q

    def state_dict(self) -> dict:
        return {"loss": self.loss.state_dict(), "optim": self.optim.state_dict(),
                "egreedy": self.egreedy.state_dict(), "target": self.target.state_dict()
                if hasattr(self.target, "state_dict") else {}, "updates": self.updates,
                **({"shift_rng": self.shift.get_state()} if self.shift is not None else {})}

    def load_state_dict(self, sd: dict) -> None:
        self.loss.load_state_dict(sd["loss"])
        self.optim.load_state_dict(sd["optim"])
        self.egreedy.load_state_dict(sd["egreedy"])
        if sd.get("target"):
            self.target.load_state_dict(sd["target"])
        self.updates = sd["updates"]
        if self.shift is not None and "shift_rng" in sd:
            self.shift.set_state(sd["shift_rng"])
