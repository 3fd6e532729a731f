"""Greedy evaluation on a fixed seed split: all episodes run as one batch, each to its end."""
from __future__ import annotations

import time

import numpy as np
import torch

from uwrl.build import make_core
from uwrl.splits import split_seed


def run_episodes(cfg, act, n_episodes: int, split: str, keep: int = 0) -> dict:
    """Run ``n_episodes`` episodes (seeds of ``split``) with ``act(obs) -> (actions, q|None)``.

    Returns metrics and, for the first ``keep`` episodes, their per-step data for recording.
    """
    core = make_core(cfg, n_episodes, split_seed(split))
    obs = core.reset()
    n = n_episodes
    active = np.ones(n, bool)
    ret = np.zeros(n, np.float64)
    length = np.zeros(n, np.int64)
    success = np.zeros(n, bool)
    maxq_sum, maxq_count = 0.0, 0
    pose0 = core.pose_vector()
    kept = [{"frames": [obs[i, -1].copy()], "pose": [pose0[i]], "action": [], "reward": [],
             "done": [], "q": []} for i in range(min(keep, n))]
    t0 = time.perf_counter()
    steps = 0
    while active.any():
        action, q = act(torch.from_numpy(obs))
        action = action.numpy().astype(np.int64)
        if q is not None:
            qmax = q.max(-1).values.numpy()
            maxq_sum += float(qmax[active].sum())
            maxq_count += int(active.sum())
        obs, r, term, trunc, info = core.step(action)
        steps += 1
        ret[active] += r[active]
        length[active] += 1
        done = term | trunc
        success |= active & info["success"]
        for i, ep in enumerate(kept):
            if active[i]:
                ep["action"].append(int(action[i]))
                ep["reward"].append(float(r[i]))
                ep["done"].append(bool(done[i]))
                ep["q"].append(q[i].numpy().copy() if q is not None else None)
                ep["frames"].append(obs[i, -1].copy())
                ep["pose"].append(info["pose"][i].copy())
        active &= ~done
    wall = time.perf_counter() - t0
    for i, ep in enumerate(kept):
        ep.update(ret=float(ret[i]), success=bool(success[i]), seed_split=split, index=i)
    return {
        "metrics": {"success_rate": float(success.mean()), "mean_return": float(ret.mean()),
                    "mean_max_q": maxq_sum / max(maxq_count, 1), "mean_length": float(length.mean())},
        "episodes": kept, "steps_per_s": steps * n / max(wall, 1e-9),
        "settings": core.describe(), "camera_topic": core.camera_topic, "pose_topics": core.pose_topics,
    }
