"""TorchRL face of any batched core (``reset(mask) -> obs``, ``step(a) -> obs, r, term, trunc,
info``, Gymnasium spaces for one environment). Specs are derived from those spaces, so models
sized from ``env.observation_spec`` / ``env.action_spec`` fit whatever task is plugged in.

A ``Dict`` observation space (the core returning a dict of arrays, e.g. {"rgb", "depth"}) puts
each of its keys at the top level of the observation Composite instead of ``obs_key``."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase


def _spec_from_space(space: gym.Space, n: int):
    if isinstance(space, gym.spaces.Dict):
        return Composite({k: _spec_from_space(sub, n) for k, sub in space.spaces.items()}, shape=(n,))
    if isinstance(space, gym.spaces.Discrete):
        return Categorical(int(space.n), shape=(n,), dtype=torch.int64)
    if isinstance(space, gym.spaces.Box):
        dtype = torch.uint8 if space.dtype == np.uint8 else torch.float32
        low = torch.as_tensor(np.array(np.broadcast_to(space.low, space.shape)), dtype=dtype).expand(n, *space.shape)
        high = torch.as_tensor(np.array(np.broadcast_to(space.high, space.shape)), dtype=dtype).expand(n, *space.shape)
        if np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high)):
            return Bounded(low.clone(), high.clone(), shape=(n, *space.shape), dtype=dtype)
        return Unbounded(shape=(n, *space.shape), dtype=dtype)
    raise TypeError(f"no TorchRL spec for space {space}")


class BatchedTorchEnv(EnvBase):
    """``obs_key`` (default: the core's ``obs_key``, else ``pixels``) holds the observation;
    boolean info entries named in ``info_keys`` travel beside it (e.g. ``success``) so collectors and evaluators can read them;
    so do ``pose`` (world poses, for recording) and, with domain randomisation, ``domain`` (the
    episode's draw as one row, uwrl.sim.randomize.DomainSampler.encode)."""

    def __init__(self, core, obs_key: str | None = None, info_keys: tuple[str, ...] = ("success",), device="cpu"):
        super().__init__(batch_size=torch.Size([core.n]), device=device)
        obs_key = obs_key or getattr(core, "obs_key", "pixels")
        self.core, self.obs_key, self.info_keys = core, obs_key, tuple(info_keys)
        n = core.n
        extra = {k: Categorical(2, shape=(n, 1), dtype=torch.bool) for k in self.info_keys}
        if getattr(core, "pose_size", 0):   # world poses for recording travel with the data
            extra["pose"] = Unbounded(shape=(n, core.pose_size), dtype=torch.float32)
        self.domain = getattr(core, "domain", None)
        if self.domain is not None:         # each step's episode draw (randomize=), for the episode records
            extra["domain"] = Unbounded(shape=(n, self.domain.width), dtype=torch.float64)
        obs_spec = _spec_from_space(core.observation_space, n)
        obs = dict(obs_spec.items()) if isinstance(core.observation_space, gym.spaces.Dict) else {obs_key: obs_spec}
        self.observation_spec = Composite({**obs, **extra}, shape=(n,))
        self.action_spec = _spec_from_space(core.action_space, n)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32)
        self.done_spec = Composite(
            {k: Categorical(2, shape=(n, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")},
            shape=(n,))

    def _obs_td(self, obs, info) -> TensorDict:
        n = self.core.n
        if isinstance(obs, dict):
            out = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in obs.items()}
        else:
            out = {self.obs_key: torch.from_numpy(np.ascontiguousarray(obs))}
        for k in self.info_keys:
            out[k] = torch.as_tensor(np.asarray(info.get(k, np.zeros(n, bool))).reshape(n, 1))
        if getattr(self.core, "pose_size", 0):
            out["pose"] = torch.as_tensor(np.asarray(info["pose"] if "pose" in info else self.core.pose_vector(), np.float32))
        if self.domain is not None:
            out["domain"] = torch.from_numpy(self.domain.encode(self.core.domain_draws))
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(-1).cpu().numpy()
        obs = self.core.reset(mask)
        td = self._obs_td(obs, {})
        for k in ("done", "terminated", "truncated"):
            td[k] = torch.zeros(self.core.n, 1, dtype=torch.bool)
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict["action"].cpu().numpy()
        obs, reward, term, trunc, info = self.core.step(action)
        td = self._obs_td(obs, info)
        n = self.core.n
        td["reward"] = torch.from_numpy(np.asarray(reward, np.float32).reshape(n, 1))
        td["terminated"] = torch.from_numpy(np.asarray(term).reshape(n, 1))
        td["truncated"] = torch.from_numpy(np.asarray(trunc).reshape(n, 1))
        td["done"] = td["terminated"] | td["truncated"]
        return td

    def _set_seed(self, seed: int | None) -> None:
        self.core.seed(0 if seed is None else int(seed))
