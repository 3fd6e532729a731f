"""Evaluation without exploration on a fixed seed split: all episodes run as one batch, each to
its end. Works for any task core: discrete or continuous actions, images or state."""
from __future__ import annotations

import time

import numpy as np
import torch
from omegaconf import OmegaConf, open_dict

from uwrl.build import make_core
from uwrl.splits import split_seed


def with_task(cfg, overrides: dict | None):
    """A copy of ``cfg`` whose task settings are patched (an evaluation scenario)."""
    if not overrides:
        return cfg
    cfg = cfg.copy() if OmegaConf.is_config(cfg) else OmegaConf.structured(cfg)
    with open_dict(cfg):
        for k, v in overrides.items():
            OmegaConf.update(cfg, f"task.{k}", v, merge=False)
    return cfg


def run_episodes(cfg, act, n_episodes: int, split: str, keep: int = 0, task_overrides: dict | None = None) -> dict:
    """Run ``n_episodes`` episodes (seeds of ``split``) with ``act(obs) -> (actions, q|None)``.

    Metrics: success rate (and every other ``success*`` flag the task reports), mean return and
    length, mean max-Q (value-based policies); where the task reports ``distance`` (to a goal),
    the final distance, the time to first come within each of ``core.success_radii`` and the
    path length of the first three pose entries (the position). The first ``keep`` episodes'
    per-step data come back for recording.
    """
    core = make_core(with_task(cfg, task_overrides), n_episodes, split_seed(split))
    discrete = hasattr(core.action_space, "n")
    obs = core.reset()
    n = n_episodes
    active = np.ones(n, bool)
    ret = np.zeros(n, np.float64)
    length = np.zeros(n, np.int64)
    flags: dict[str, np.ndarray] = {}
    final_distance = np.full(n, np.nan)
    radii = list(getattr(core, "success_radii", ()))
    arrive = {r: np.full(n, np.nan) for r in radii}
    dt = float(getattr(core, "control_period", 1.0))
    pos_prev = core.pose_vector()[:, :3].astype(np.float64)
    path = np.zeros(n)
    maxq_sum, maxq_count = 0.0, 0
    camera = core.camera_topic is not None
    row = (lambda o, i: {k: v[i] for k, v in o.items()}) if isinstance(obs, dict) else (lambda o, i: o[i])
    frame = lambda o, i: np.array(core.camera_frame(row(o, i)))  # noqa: E731
    pose0 = core.pose_vector()
    kept = [{"frames": [frame(obs, i)] if camera else [], "pose": [pose0[i]], "action": [], "reward": [],
             "done": [], "q": [], **({} if camera else {"state": [obs[i].copy()]})} for i in range(min(keep, n))]
    if hasattr(core, "scene_boxes"):   # static geometry (obstacles) of each kept episode
        for i, ep in enumerate(kept):
            ep["scene"] = core.scene_boxes(i)
    t0 = time.perf_counter()
    steps = 0
    while active.any():
        action, q = act({k: torch.from_numpy(v) for k, v in obs.items()} if isinstance(obs, dict)
                        else torch.from_numpy(obs))
        action = action.numpy().astype(np.int64) if discrete else action.numpy()
        if q is not None:
            qmax = q.max(-1).values.numpy()
            maxq_sum += float(qmax[active].sum())
            maxq_count += int(active.sum())
        obs, r, term, trunc, info = core.step(action)
        steps += 1
        ret[active] += r[active]
        length[active] += 1
        done = term | trunc
        for k, v in info.items():
            if k.startswith("success"):
                flags[k] = flags.get(k, np.zeros(n, bool)) | (active & np.asarray(v, bool))
        if "distance" in info:
            d = np.asarray(info["distance"], np.float64)
            final_distance[active] = d[active]
            for rad, t_arr in arrive.items():
                first = active & np.isnan(t_arr) & (d < rad)
                t_arr[first] = length[first] * dt
        pos = np.asarray(info["pose"], np.float64)[:, :3]
        path[active] += np.linalg.norm(pos - pos_prev, axis=1)[active]
        pos_prev = pos
        for i, ep in enumerate(kept):
            if active[i]:
                ep["action"].append(action[i].tolist() if not discrete else int(action[i]))
                ep["reward"].append(float(r[i]))
                ep["done"].append(bool(done[i]))
                ep["q"].append(q[i].numpy().copy() if q is not None else None)
                if camera:
                    ep["frames"].append(frame(obs, i))
                else:                      # state tasks record the state beside each step
                    ep["state"].append(obs[i].copy())
                ep["pose"].append(info["pose"][i].copy())
        active &= ~done
    wall = time.perf_counter() - t0
    success = flags.get("success", np.zeros(n, bool))
    for i, ep in enumerate(kept):
        ep.update(ret=float(ret[i]), success=bool(success[i]), seed_split=split, index=i)
    metrics = {"success_rate": float(success.mean()), "mean_return": float(ret.mean()),
               "mean_length": float(length.mean())}
    if maxq_count:
        metrics["mean_max_q"] = maxq_sum / maxq_count
    for k, v in sorted(flags.items()):
        if k != "success":
            metrics[f"{k}_rate"] = float(v.mean())
    if not np.isnan(final_distance).all():
        metrics["final_distance"] = float(np.nanmean(final_distance))
        metrics["final_distance_std"] = float(np.nanstd(final_distance))
        metrics["path_length"] = float(path.mean())
        for rad, t_arr in arrive.items():   # mean over the episodes that arrived; the fraction beside it
            tag = f"{rad * 100:g}cm".replace(".", "p")
            metrics[f"time_to_{tag}"] = float(np.nanmean(t_arr)) if (~np.isnan(t_arr)).any() else float("nan")
            metrics[f"arrived_{tag}_rate"] = float((~np.isnan(t_arr)).mean())
    return {
        "metrics": metrics, "episodes": kept, "steps_per_s": steps * n / max(wall, 1e-9),
        "settings": core.describe(), "camera_topic": core.camera_topic, "pose_topics": core.pose_topics,
    }
