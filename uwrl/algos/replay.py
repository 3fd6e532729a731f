"""A compact replay buffer for image observations: every observation is stored once, in a ring of
frames, and a transition holds two slot numbers (its observation and the next one) instead of two
copies. Depth in metres is stored as 16-bit millimetres (0 … 65.535 m), uint8 images as they
are. 50 000 transitions of 416x128 depth take 50 000 x 1.04 x 106 kB = 5.5 GB instead of the
2 x 213 kB = 21 GB of a TensorDict buffer holding float32 ``obs`` and ``("next", obs)``.

Consecutive steps of one env share a frame: the next observation of step t is the observation of
step t+1 unless the episode ended (then the terminal frame and the reset frame are both kept).
The frame ring is larger than the transition ring (``frame_margin``); a transition whose frame
was overwritten all the same (many very short episodes) is never sampled: every slot carries the
write count that filled it and a transition the counts it saw.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

__all__ = ["CompactReplay", "NStepReturns"]

MM = 1000.0


class CompactReplay:
    """``obs_key`` observations of ``obs_shape`` (uint8 images or float depth in m up to ``high``);
    ``capacity`` transitions; ``batch_size`` per ``sample()``."""

    def __init__(self, obs_key: str, obs_shape: tuple[int, ...], obs_dtype: torch.dtype, high: float,
                 capacity: int, batch_size: int, n_envs: int, frame_margin: float = 0.1, seed: int = 0):
        self.obs_key, self.shape, self.capacity, self.batch_size = obs_key, tuple(obs_shape), int(capacity), int(batch_size)
        self.out_dtype = obs_dtype
        if obs_dtype == torch.uint8:
            self.store, self.scale = np.uint8, None
        elif obs_dtype.is_floating_point and high <= 65535 / MM:
            self.store, self.scale = np.uint16, MM
        else:
            self.store, self.scale = np.float32, None
        self.n_frames = self.capacity + max(int(self.capacity * frame_margin), 2 * n_envs + 2)
        # np.zeros maps pages lazily: memory grows with what is written, not with the capacity
        self.frames = np.zeros((self.n_frames, *self.shape), self.store)
        self.frame_gen = np.full(self.n_frames, -1, np.int64)
        self.writes = 0                                   # frames written so far (the slot is writes % n_frames)
        c = self.capacity
        self.slot = np.zeros((c, 2), np.int64)            # obs, next
        self.gen = np.full((c, 2), -2, np.int64)
        self.action = None
        self.reward = np.zeros(c, np.float32)
        self.terminated = np.zeros(c, bool)
        self.truncated = np.zeros(c, bool)
        self.added = 0                                    # transitions added so far
        self.n_envs = int(n_envs)
        self.last = [None] * self.n_envs                  # per env: (slot, gen) of its latest next frame, or None after a done
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return min(self.added, self.capacity)

    @property
    def nbytes(self) -> int:
        """Bytes the buffer takes when full (frames + transition fields)."""
        per_action = 0 if self.action is None else self.action.itemsize * int(np.prod(self.action.shape[1:]))
        return int(self.frames.nbytes + self.frame_gen.nbytes + self.slot.nbytes + self.gen.nbytes
                   + self.capacity * (4 + 2 + per_action))

    def _encode(self, x: torch.Tensor) -> np.ndarray:
        a = x.numpy()
        if self.scale is not None:
            return np.clip(np.rint(a * self.scale), 0, 65535).astype(np.uint16)
        return a.astype(self.store, copy=False)

    def _write(self, frame: np.ndarray) -> tuple[int, int]:
        s = self.writes % self.n_frames
        self.frames[s] = frame
        self.frame_gen[s] = self.writes
        self.writes += 1
        return s, self.writes - 1

    def extend(self, batch) -> None:
        """A collected batch [n_envs, T] (``obs_key``, ``action``, ``("next", ...)``) in time order."""
        if batch.batch_dims != 2 or batch.shape[0] != self.n_envs:
            raise ValueError(f"CompactReplay.extend takes a [n_envs={self.n_envs}, T] batch (got {tuple(batch.shape)})")
        obs = self._encode(batch[self.obs_key])
        nxt = self._encode(batch["next", self.obs_key])
        act = batch["action"].numpy()
        if self.action is None:
            self.action = np.zeros((self.capacity, *act.shape[2:]), act.dtype)
        rew = batch["next", "reward"].reshape(*batch.shape).numpy()
        term = batch["next", "terminated"].reshape(*batch.shape).numpy()
        trunc = batch["next", "truncated"].reshape(*batch.shape).numpy()
        for e in range(self.n_envs):
            for t in range(batch.shape[1]):
                first = self.last[e] if self.last[e] is not None else self._write(obs[e, t])
                second = self._write(nxt[e, t])
                i = self.added % self.capacity
                self.slot[i] = first[0], second[0]
                self.gen[i] = first[1], second[1]
                self.action[i] = act[e, t]
                self.reward[i], self.terminated[i], self.truncated[i] = rew[e, t], term[e, t], trunc[e, t]
                self.added += 1
                self.last[e] = None if (term[e, t] or trunc[e, t]) else second

    def _decode(self, slots: np.ndarray) -> torch.Tensor:
        x = torch.from_numpy(self.frames[slots])
        if self.scale is not None:
            return x.to(torch.float32) / self.scale
        return x.to(self.out_dtype)

    def sample(self, batch_size: int | None = None) -> TensorDict:
        """Uniform over the stored transitions whose two frames are still in the ring."""
        n = batch_size or self.batch_size
        if len(self) == 0:
            raise RuntimeError("CompactReplay.sample before any transition was added")
        idx = self.rng.integers(0, len(self), n)
        for _ in range(100):
            bad = (self.frame_gen[self.slot[idx]] != self.gen[idx]).any(1)
            if not bad.any():
                break
            idx[bad] = self.rng.integers(0, len(self), int(bad.sum()))
        else:
            raise RuntimeError("CompactReplay: no valid transitions (episodes far shorter than frame_margin allows)")
        term = torch.from_numpy(self.terminated[idx])[:, None]
        trunc = torch.from_numpy(self.truncated[idx])[:, None]
        return TensorDict({
            self.obs_key: self._decode(self.slot[idx, 0]),
            "action": torch.from_numpy(self.action[idx]),
            "next": {self.obs_key: self._decode(self.slot[idx, 1]),
                     "reward": torch.from_numpy(self.reward[idx])[:, None],
                     "terminated": term, "truncated": trunc, "done": term | trunc},
        }, batch_size=[n])

    # -- checkpoint -----------------------------------------------------------------------------
    def dumps(self, path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        used = min(self.writes, self.n_frames)
        np.save(path / "frames.npy", self.frames[:used])
        m = len(self)
        np.savez(path / "transitions.npz", frame_gen=self.frame_gen, slot=self.slot[:m], gen=self.gen[:m],
                 action=self.action[:m], reward=self.reward[:m], terminated=self.terminated[:m],
                 truncated=self.truncated[:m])
        (path / "meta.json").write_text(json.dumps({"writes": self.writes, "added": self.added,
                                                    "n_frames": self.n_frames, "capacity": self.capacity}))

    def loads(self, path) -> None:
        path = Path(path)
        meta = json.loads((path / "meta.json").read_text())
        if meta["n_frames"] != self.n_frames or meta["capacity"] != self.capacity:
            raise ValueError(f"{path}: a replay buffer of capacity {meta['capacity']}, this run has {self.capacity} "
                             f"(fix: resume with the run's own algo.buffer_size)")
        frames = np.load(path / "frames.npy")
        self.frames[:len(frames)] = frames
        t = np.load(path / "transitions.npz")
        m = len(t["slot"])
        self.frame_gen[:] = t["frame_gen"]
        self.slot[:m], self.gen[:m] = t["slot"], t["gen"]
        self.action = np.zeros((self.capacity, *t["action"].shape[1:]), t["action"].dtype)
        self.action[:m] = t["action"]
        self.reward[:m], self.terminated[:m], self.truncated[:m] = t["reward"], t["terminated"], t["truncated"]
        self.writes, self.added = int(meta["writes"]), int(meta["added"])
        self.last = [None] * self.n_envs    # a resumed run starts from fresh resets: no frame to share


class NStepReturns:
    """Collected batches [n_envs, T] -> n-step transitions (Sutton & Barto 2018, §7.1): from step t,
    the discounted rewards r_t + γ r_{t+1} + … of up to ``n`` steps, the observation after the last
    of them, and ``steps_to_next_obs`` = how many steps that is, so TorchRL's TD(0) estimator
    bootstraps with γ^k (its ``steps_to_next_obs`` key). A window stops at the episode's end: a
    terminated one carries ``terminated`` (no bootstrap), a truncated one (time limit) only
    ``truncated`` (bootstrapped from its last observation). The last ``n - 1`` steps of each env
    wait for the next batch; :meth:`__call__` returns the flat transitions it completes (None: none yet)."""

    def __init__(self, n: int, gamma: float, obs_key: str):
        if n < 1:
            raise ValueError(f"n-step returns need n >= 1 (got {n}) (fix: algo.n_step=1 for one-step targets)")
        self.n, self.gamma, self.obs_key = int(n), float(gamma), obs_key
        self.carry = None                              # the last n - 1 steps of each env, not yet emitted
        self.carry_valid = None

    def _fields(self, batch) -> TensorDict:
        nxt = batch["next"]
        done = nxt["done"] if "done" in nxt.keys() else nxt["terminated"] | nxt["truncated"]
        return TensorDict({self.obs_key: batch[self.obs_key], "action": batch["action"],
                           "next": {self.obs_key: nxt[self.obs_key], "reward": nxt["reward"],
                                    "terminated": nxt["terminated"], "truncated": nxt["truncated"],
                                    "done": done}}, batch_size=batch.shape)

    def __call__(self, batch) -> TensorDict:
        if batch.batch_dims != 2:
            raise ValueError(f"NStepReturns takes a [n_envs, T] batch (got {tuple(batch.shape)})")
        e, t = batch.shape
        cur = self._fields(batch)
        if self.carry is None:
            self.carry = cur[:, :0].clone()
            self.carry_valid = torch.zeros(e, 0, dtype=torch.bool)
        w = torch.cat([self.carry, cur], 1)                  # [E, L]: steps still owed, then the new ones
        valid = torch.cat([self.carry_valid, torch.ones(e, t, dtype=torch.bool)], 1)
        length = w.shape[1]
        starts = max(0, length - (self.n - 1))              # starts with n steps of future in the window
        self.carry, self.carry_valid = w[:, starts:].clone(), valid[:, starts:].clone()
        if starts == 0:
            return None
        reward = w["next", "reward"][..., 0].double()       # [E, L]
        done = w["next", "done"][..., 0]
        s = torch.arange(starts)
        ret = torch.zeros(e, starts, dtype=torch.float64)
        end = torch.full((e, starts), -1, dtype=torch.long)
        alive = torch.ones(e, starts, dtype=torch.bool)
        for k in range(self.n):
            idx = s + k                                      # < length: starts leave n - 1 steps after them
            ret += alive * (self.gamma ** k) * reward[:, idx]
            d = done[:, idx]
            stop = alive & (d | (k == self.n - 1))
            end = torch.where(stop, idx[None].expand(e, -1), end)
            alive &= ~d
        rows = torch.arange(e)[:, None].expand(-1, starts)
        last = w["next"][rows, end]                          # [E, starts]: the step each window ends on
        out = TensorDict({self.obs_key: w[self.obs_key][:, :starts], "action": w["action"][:, :starts],
                          "steps_to_next_obs": (end - s[None] + 1)[..., None],
                          "next": {self.obs_key: last[self.obs_key],
                                   "reward": ret.to(w["next", "reward"].dtype)[..., None],
                                   "terminated": last["terminated"], "truncated": last["truncated"],
                                   "done": last["done"]}}, batch_size=[e, starts])
        return out[valid[:, :starts]]
