"""A2C and PPO on TorchRL for continuous actions: a tanh-squashed Gaussian policy and a value
network, both MLPs sized from the env's specs; GAE advantages over a batch collected from
many environments in parallel; the on-policy trainer (uwrl.train.onpolicy) drives them.

The two differ only in the loss and in how often one batch is reused:
A2C (the seed-004 algorithm, SB3's defaults: short rollouts, one pass, RMSprop) and PPO
(clipped surrogate, several epochs of minibatches, Adam). Evaluation uses the mean action,
``tanh(loc)`` scaled to the action bounds (the squashed mean of the Gaussian).
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from tensordict.nn import AddStateIndependentNormalScale, NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.modules import MLP, IndependentNormal, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import A2CLoss, ClipPPOLoss
from torchrl.objectives.value import GAE

from uwrl.algos.networks import gradient_step
from uwrl.registry import ALGOS, NETWORKS
from uwrl.checks import require
from dataclasses import dataclass, field


@dataclass
class ActorCriticConfig:
    """PPO's defaults (CleanRL/SB3 continuous-control values); A2C's below."""
    hidden: list[int] = field(default_factory=lambda: [64, 64])
    network: str = "nature_cnn"           # the torso of an image observation (a Dict observation's obs_key image,
                                          # its 1-D entries joined after the torso); vectors use the MLP alone
    activation: str = "tanh"              # tanh | relu | elu
    state_independent_std: bool = True    # one learned log-std per action (else predicted by the net)
    distribution: str = "tanh_normal"     # tanh_normal (squashed into the bounds) | normal (SB3's: sample clipped for the env)
    init_log_std: float = 0.0
    gamma: float = 0.99
    gae_lambda: float = 0.95
    lr: float = 3e-4
    lr_schedule: str = "constant"         # constant | linear (to 0 at trainer.total_frames)
    optimizer: str = "adam"               # adam | rmsprop
    epochs: int = 10                      # passes over each collected batch
    minibatch_size: int = 4096            # frames per gradient step (>= the batch = the whole batch)
    clip_epsilon: float = 0.2             # PPO only
    normalize_advantage: bool = True      # PPO only
    entropy_coeff: float = 0.0
    critic_coeff: float = 0.5
    max_grad_norm: float = 0.5
    reward_scale: float = 0.1             # rewards are multiplied by this for learning (reports stay unscaled)

    def __post_init__(self) -> None:
        require(self.activation in ("tanh", "relu", "elu"), f"algo.activation must be tanh, relu or elu (got {self.activation})")
        require(self.optimizer in ("adam", "rmsprop"), f"algo.optimizer must be adam or rmsprop (got {self.optimizer})")
        require(self.lr_schedule in ("constant", "linear"), f"algo.lr_schedule must be constant or linear (got {self.lr_schedule})")
        require(self.distribution in ("tanh_normal", "normal"), f"algo.distribution must be tanh_normal or normal (got {self.distribution})")
        require(len(self.hidden) > 0 and min(self.hidden) > 0, f"algo.hidden must be positive layer widths (got {self.hidden})")
        require(0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1, "algo: need 0 < gamma <= 1 and 0 <= gae_lambda <= 1")
        require(self.lr > 0 and self.epochs > 0 and self.minibatch_size > 0, "algo.lr, epochs and minibatch_size must be > 0")
        require(self.reward_scale > 0 and self.max_grad_norm > 0, "algo.reward_scale and max_grad_norm must be > 0")


@dataclass
class A2CConfig(ActorCriticConfig):
    """SB3's A2C defaults (the seed trained Stable Baselines' A2C): 5-step rollouts, one pass,
    RMSprop 7e-4, no GAE smoothing (lambda 1), no advantage normalisation."""
    distribution: str = "normal"          # SB3's: without a ratio clip, tanh's log-Jacobian diverges once actions saturate
    lr: float = 7e-4
    optimizer: str = "rmsprop"
    gae_lambda: float = 1.0
    epochs: int = 1
    minibatch_size: int = 1_000_000
    normalize_advantage: bool = False

ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}


class ImageStateNet(nn.Module):
    """An actor's or critic's body on a Dict observation: ``torso(image)`` (uint8 scaled to [0, 1], a
    float image by ``scale``, 1 / its upper bound) joined with the observation's state vectors, then
    the MLP."""

    def __init__(self, torso: nn.Module, scale: float, n_state: int, out: int, hidden: list[int], act):
        super().__init__()
        self.torso, self.scale = torso, float(scale)
        self.mlp = MLP(in_features=torso.out_dim + n_state, out_features=out, num_cells=hidden, activation_class=act)

    def forward(self, image: torch.Tensor, *state: torch.Tensor) -> torch.Tensor:
        lead = image.shape[:-3]                  # any leading dims ([envs, time] in GAE): the torso sees (N, C, H, W)
        x = image.float() / 255.0 if image.dtype == torch.uint8 else image.float() * self.scale
        f = self.torso(x.reshape(-1, *image.shape[-3:])).reshape(*lead, -1)
        return self.mlp(torch.cat([f, *(v.float() for v in state)], -1))


class _Then(nn.Sequential):
    """nn.Sequential whose first module takes several inputs (its state-dict keys are Sequential's)."""

    def forward(self, *inputs):
        x = self[0](*inputs)
        for m in self[1:]:
            x = m(x)
        return x


class ActorCritic:
    """Policy, value network, GAE and optimiser; ``loss`` is set by the subclass."""


    def __init__(self, cfg, env):
        self.cfg = cfg
        self.obs_key = obs_key = env.obs_key
        spec = env.action_spec[0] if env.batch_size else env.action_spec
        act_dim = int(spec.shape[-1])
        self.low, self.high = spec.space.low.clone(), spec.space.high.clone()
        act = ACTIVATIONS[cfg.activation]
        hidden = list(cfg.hidden)
        body, self.in_keys = self._bodies(cfg, env, hidden, act)
        if cfg.state_independent_std:   # SB3's and the PPO papers' choice: one learned log-std per action
            head = _Then(body(act_dim), AddStateIndependentNormalScale(act_dim, init_value=cfg.init_log_std))
        else:
            head = _Then(body(2 * act_dim), NormalParamExtractor())
        params_module = TensorDictModule(head, in_keys=self.in_keys, out_keys=["loc", "scale"])
        if cfg.distribution == "tanh_normal":
            self.actor = ProbabilisticActor(
                params_module, in_keys=["loc", "scale"], spec=spec, distribution_class=TanhNormal,
                distribution_kwargs={"low": spec.space.low, "high": spec.space.high}, return_log_prob=True)
            self.policy, self.action_key = self.actor, "action"
        else:   # SB3's Gaussian: the loss sees the sample, the env its explicit clip to the bounds
            self.actor = ProbabilisticActor(params_module, in_keys=["loc", "scale"], out_keys=["raw_action"],
                                            distribution_class=IndependentNormal, return_log_prob=True)
            low, high = self.low, self.high
            clip = TensorDictModule(lambda a: torch.maximum(torch.minimum(a, high), low),
                                    in_keys=["raw_action"], out_keys=["action"])
            self.policy, self.action_key = TensorDictSequential(self.actor, clip), "raw_action"
        self.value = ValueOperator(body(1), in_keys=self.in_keys)
        self._init_weights()
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.gae_lambda, value_network=self.value, average_gae=False)
        self.loss = self.make_loss()
        self.loss.set_keys(terminated="terminated", done="done", action=self.action_key)
        params = list(self.actor.parameters()) + list(self.value.parameters())
        self.optim = (torch.optim.RMSprop(params, lr=cfg.lr, alpha=0.99, eps=1e-5) if cfg.optimizer == "rmsprop"
                      else torch.optim.Adam(params, lr=cfg.lr, eps=1e-5))
        self.updates = 0

    @staticmethod
    def _bodies(cfg, env, hidden: list[int], act):
        """(out_features -> a new actor or critic body, the observation keys it reads): the MLP on a
        vector observation; on a Dict observation ``algo.network``'s torso on the ``obs_key`` image
        and its 1-D entries (e.g. ``state``) joined after it."""
        obs_key = env.obs_key
        space = getattr(getattr(env, "core", None), "observation_space", None)
        if not isinstance(space, gym.spaces.Dict):
            obs_dim = int(env.observation_spec[obs_key].shape[-1])
            return (lambda out: MLP(in_features=obs_dim, out_features=out, num_cells=hidden, activation_class=act)), [obs_key]
        image = space.spaces[obs_key]
        require(len(image.shape) == 3, f"algo.{cfg.name}: the observation's {obs_key} has shape {image.shape}, not an "
                                       f"image (C, H, W) (fix: a task whose obs_key names its image)")
        state = [k for k, sp in space.spaces.items() if k != obs_key and len(sp.shape) == 1]
        n_state = sum(int(space.spaces[k].shape[0]) for k in state)
        high = float(np.max(image.high)) if image.dtype != np.uint8 else 255.0
        torso = NETWORKS.get(cfg.network)
        return (lambda out: ImageStateNet(torso(tuple(image.shape)), 1.0 / high, n_state, out, hidden, act)), \
            [obs_key, *state]

    def _init_weights(self) -> None:
        """Orthogonal init, small policy output (near-zero mean action at the start): CleanRL/SB3."""
        for net, out_gain in ((self.actor, 0.01), (self.value, 1.0)):
            linears = [m for m in net.modules() if isinstance(m, nn.Linear)]
            for i, m in enumerate(linears):
                nn.init.orthogonal_(m.weight, gain=out_gain if i == len(linears) - 1 else 2 ** 0.5)
                nn.init.zeros_(m.bias)

    def make_loss(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def set_lr(self, lr: float) -> None:
        for g in self.optim.param_groups:
            g["lr"] = lr

    def learn(self, batch) -> list[dict[str, float]]:
        """Spend one collected [envs, time] batch: ``epochs`` passes of shuffled minibatches, the
        GAE advantages recomputed with the latest critic before each pass (as PPO does)."""
        rows = []
        for _ in range(self.cfg.epochs):
            with torch.no_grad():
                self.gae(batch)
            flat = batch.reshape(-1)
            for idx in torch.randperm(flat.numel()).split(min(self.cfg.minibatch_size, flat.numel())):
                rows.append(self.update(flat[idx]))
        return rows

    def update(self, minibatch) -> dict[str, float]:
        out = self.loss(minibatch)
        loss = sum(v for k, v in out.items() if k.startswith("loss_"))
        grad = gradient_step(loss, self.optim, self.loss.parameters(), self.cfg.max_grad_norm,
                             f"{self.cfg.name} update {self.updates}", "fix: lower algo.lr or algo.reward_scale")
        self.updates += 1
        row = {f"train/{k}": float(v.detach()) for k, v in out.items() if k.startswith("loss_") or k in ("entropy", "clip_fraction", "kl_approx")}
        row["train/grad_norm"] = grad
        return row

    @torch.no_grad()
    def act_mean(self, obs: torch.Tensor) -> tuple[torch.Tensor, None]:
        """The mean action, no sampling: tanh(loc) mapped to the bounds (tanh_normal), or loc
        clipped to them (normal)."""
        inputs = [obs[k] for k in self.in_keys] if isinstance(obs, dict) else [obs.float()]
        loc, _ = self.actor.module[0].module(*inputs)
        if self.cfg.distribution == "tanh_normal":
            return self.low + (torch.tanh(loc) + 1) * 0.5 * (self.high - self.low), None
        return torch.maximum(torch.minimum(loc, self.high), self.low), None

    act_greedy = act_mean   # the evaluator's name for "the policy without exploration"

    def state_dict(self) -> dict:
        return {"policy": self.actor.state_dict(), "value": self.value.state_dict(),
                "optim": self.optim.state_dict(), "updates": self.updates}

    def load_state_dict(self, sd: dict) -> None:
        self.actor.load_state_dict(sd["policy"])
        self.value.load_state_dict(sd["value"])
        self.optim.load_state_dict(sd["optim"])
        self.updates = sd["updates"]


@ALGOS.register("ppo", schema=ActorCriticConfig, trainer="onpolicy")
class PPO(ActorCritic):
    def make_loss(self):
        c = self.cfg
        return ClipPPOLoss(self.actor, self.value, clip_epsilon=c.clip_epsilon, entropy_coeff=c.entropy_coeff,
                           critic_coeff=c.critic_coeff, loss_critic_type="l2", normalize_advantage=c.normalize_advantage)


@ALGOS.register("a2c", schema=A2CConfig, trainer="onpolicy")
class A2C(ActorCritic):
    def make_loss(self):
        c = self.cfg
        return A2CLoss(self.actor, self.value, entropy_coeff=c.entropy_coeff, critic_coeff=c.critic_coeff,
                       loss_critic_type="l2")
