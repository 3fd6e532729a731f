"""Evaluation without exploration on a fixed seed split: all episodes run as one batch, each to
its end. Works for any task core: discrete or continuous actions, images or state."""
from __future__ import annotations

import sys
import time

import numpy as np
import torch
from omegaconf import OmegaConf, open_dict
from tqdm import tqdm

from uwrl.build import make_core
from uwrl.envs.perceived import accepts_active
from uwrl.splits import split_seed
from uwrl.train.episodes import EpisodeBuilder



def with_task(cfg, overrides: dict | None):
    """A copy of ``cfg`` whose task settings are patched (an evaluation scenario)."""
    if not overrides:
        return cfg
    cfg = cfg.copy() if OmegaConf.is_config(cfg) else OmegaConf.structured(cfg)
    with open_dict(cfg):
        for k, v in overrides.items():
            OmegaConf.update(cfg, f"task.{k}", v, merge=False)
    return cfg


def reference_policy(cfg, core):
    """``trainer.reference``'s privileged planner (its schema's defaults) attached to ``core``, or None."""
    from uwrl.registry import ALGOS

    name = OmegaConf.select(cfg, "trainer.reference", default=None)
    if not name:
        return None
    entry = ALGOS.entry(name)
    if entry.info.get("trainer") != "evaluate" or not hasattr(entry.builder, "attach_core"):
        planners = sorted(e.name for e in ALGOS.entries() if e.info.get("trainer") == "evaluate"
                          and hasattr(e.builder, "attach_core"))
        raise ValueError(f"trainer.reference={name} is not a planner that reads the task core (fix: one of "
                         f"{', '.join(planners)}, or trainer.reference=null)")
    ref = entry.builder(entry.schema() if entry.schema else None)
    ref.attach_core(core)
    return ref


def reference_errors(core, action: np.ndarray, ref: np.ndarray) -> dict[str, np.ndarray]:
    """Per env, the squared error of the action against the reference's, summed within each of the
    core's ``action_parts`` (name -> slice; the whole action if it has none), as seed 003's Eq. 5 sums
    its two branches: ``xyz`` in m^2; a part named ``quaternion`` up to sign (q and -q are one rotation)."""
    parts = getattr(core, "action_parts", None) or {"action": slice(None)}
    out = {}
    for name, sl in parts.items():
        d = action[:, sl] - ref[:, sl]
        e = (d ** 2).sum(1)
        if name == "quaternion":
            e = np.minimum(e, ((action[:, sl] + ref[:, sl]) ** 2).sum(1))
        out[name] = e
    return out


def run_episodes(cfg, act, n_episodes: int, split: str, keep: int = 0, task_overrides: dict | None = None) -> dict:
    """Run ``n_episodes`` episodes (seeds of ``split``) with ``act(obs) -> (actions, q|None)`` or
    ``(actions, q|None, {topic: (B, ...) images})`` (what the policy wants drawn, e.g. its chosen
    direction). ``cfg.perception`` (when not none) runs on the observations first, as in training.

    Metrics: success rate and the rate of every other boolean the task reports (``collision``,
    ``escape``, ``success_10cm`` ...), mean return and length, mean max-Q (value-based
    policies), ``loop_rate`` where the core has a ``discrete_state()`` (hashable rows: the
    fraction of episodes that come back to a state they were in), ``control_hz`` (vehicle
    steps per wall-clock second of the whole loop: render, perception and policy, the batch of ``n_episodes`` together), the mean final value of each
    of the core's ``final_values`` (per-episode quantities the task declares); where the task reports ``distance`` (to a goal), the
    final distance, the time to first come within each of ``core.success_radii`` and the path
    length of the first three pose entries (the position). With ``trainer.reference`` (a privileged
    planner), ``reference_sq_error`` (and one per action part): the mean over every visited state of the
    squared difference between the policy's action and the planner's there. The first ``keep`` episodes'
    per-step data come back for recording, with every image observation (ground truth and
    predicted maps) as extra image topics, and, where the core draws actions (``draw_actions``), the
    camera frame with the policy's action (and the reference's) drawn on it.
    """
    cfg = with_task(cfg, task_overrides)
    core = make_core(cfg, n_episodes, split_seed(split))
    attach = getattr(getattr(act, "__self__", None), "attach_core", None)
    if attach is not None:       # a privileged policy (an expert on the true state) reads this core
        attach(core)
    # a core that can leave finished episodes standing (no physics, no render) is told which run on
    partial = accepts_active(core)
    final_values = tuple(getattr(core, "final_values", ()))
    discrete = hasattr(core.action_space, "n")
    obs = core.reset()
    ref = reference_policy(cfg, core)
    ref_sq: dict[str, float] = {}
    ref_steps = 0
    draw_actions = getattr(core, "draw_actions", None)
    n = n_episodes
    active = np.ones(n, bool)
    ret = np.zeros(n, np.float64)
    length = np.zeros(n, np.int64)
    flags: dict[str, np.ndarray] = {}
    finals: dict[str, np.ndarray] = {}
    final_distance = np.full(n, np.nan)
    radii = list(getattr(core, "success_radii", ()))
    arrive = {r: np.full(n, np.nan) for r in radii}
    dt = float(getattr(core, "control_period", 1.0))
    pos_prev = core.pose_vector()[:, :3].astype(np.float64)
    path = np.zeros(n)
    maxq_sum, maxq_count = 0.0, 0
    # a core with a discrete state (the arm's joint lattice) gives the loop rate: the fraction of
    # episodes that revisit a state they were in, where a deterministic greedy policy may cycle
    discrete_state = getattr(core, "discrete_state", None)
    if discrete_state is not None:
        visited = [{s.tobytes()} for s in discrete_state()]
        looped = np.zeros(n, bool)
    camera = core.camera_topic is not None
    row = (lambda o, i: {k: v[i] for k, v in o.items()}) if isinstance(obs, dict) else (lambda o, i: o[i])
    frame = lambda o, i: np.array(core.camera_frame(row(o, i)))  # noqa: E731
    base = core.camera_topic.rsplit("/", 1)[0] if camera else ""

    def maps(o, i, drawn=None) -> dict:
        """Every single-channel float map of the observation (depth, its ground truth, transmission)
        as an image topic beside the camera, depth as 16-bit millimetres; and what the policy drew."""
        out = {}
        if isinstance(o, dict):
            for k, v in o.items():
                a = np.asarray(v[i])
                if a.dtype.kind == "f" and a.ndim == 3 and a.shape[0] == 1:
                    a = a[0]
                    out[f"{base}/{k}"] = (np.clip(np.rint(a * 1000), 0, 65535).astype(np.uint16)
                                          if not k.startswith("transmission") else (np.clip(a, 0, 1) * 255).astype(np.uint8))
        for k, v in (drawn or {}).items():
            out[f"{base}/{k}"] = np.asarray(v[i])
        return out

    def keep_state(ep: EpisodeBuilder, o, i: int, pose) -> None:
        vec = o.get("state") if isinstance(o, dict) else None       # beside a camera: the Dict's state vector
        ep.state(pose, frame=frame(o, i) if camera else None,
                 state=(None if vec is None or np.ndim(vec) != 2 else vec[i]) if camera else o[i],
                 images=maps(o, i) if camera else None)

    pose0 = core.pose_vector()
    kept = [EpisodeBuilder(camera, maps=camera) for _ in range(min(keep, n))]
    for i, ep in enumerate(kept):
        keep_state(ep, obs, i, pose0[i])
        if hasattr(core, "scene_boxes"):   # static geometry (obstacles) of each kept episode
            ep.ep["scene"] = core.scene_boxes(i)
    # finished episodes of n; leave=False: inside a training run it clears under the training's bar
    bar = tqdm(total=n, unit="ep", desc=f"eval {split}", leave=False, dynamic_ncols=True, file=sys.stderr,
               disable=not OmegaConf.select(cfg, "logger.progress", default=True), mininterval=1.0 if sys.stderr.isatty() else 30.0)
    t0 = time.perf_counter()
    steps = 0
    while active.any():
        obs_t = {k: torch.as_tensor(v) for k, v in obs.items()} if isinstance(obs, dict) else torch.from_numpy(obs)
        out = act(obs_t)
        action, q = out[0], out[1]
        drawn = out[2] if len(out) > 2 else None
        if kept and drawn:       # the policy's drawing of this step goes with the frame it acted on
            for i, ep in enumerate(kept):
                if active[i]:
                    ep.draw(maps({}, i, drawn))
        action = action.numpy().astype(np.int64) if discrete else action.numpy()
        ref_action = None
        if ref is not None:      # the planner at the same state, before the policy's action moves it
            ref_action = ref.act_greedy(obs_t)[0].numpy()
            for k, e in reference_errors(core, np.asarray(action, np.float64).reshape(n, -1),
                                         np.asarray(ref_action, np.float64).reshape(n, -1)).items():
                ref_sq[k] = ref_sq.get(k, 0.0) + float(e[active].sum())
            ref_steps += int(active.sum())
        if kept and draw_actions is not None and camera:
            for i, ep in enumerate(kept):
                img = draw_actions(i, frame(obs, i), action[i], None if ref_action is None else ref_action[i]) \
                    if active[i] else None
                if img is not None:
                    ep.draw({f"{base}/actions": img})
        if q is not None:
            qmax = q.max(-1).values.numpy()
            maxq_sum += float(qmax[active].sum())
            maxq_count += int(active.sum())
        obs, r, term, trunc, info = core.step(action, active=active) if partial else core.step(action)
        steps += 1
        ret[active] += r[active]
        length[active] += 1
        done = term | trunc
        for k, v in info.items():
            v = np.asarray(v)
            if v.dtype == bool and v.shape == (n,):
                flags[k] = flags.get(k, np.zeros(n, bool)) | (active & v)
            elif k in final_values:
                finals.setdefault(k, np.zeros(n))[active] = v[active]
        if "distance" in info:
            d = np.asarray(info["distance"], np.float64)
            final_distance[active] = d[active]
            for rad, t_arr in arrive.items():
                first = active & np.isnan(t_arr) & (d < rad)
                t_arr[first] = length[first] * dt
        if discrete_state is not None:
            for i, s in zip(np.flatnonzero(active & ~looped), discrete_state()[active & ~looped]):
                key = s.tobytes()
                looped[i] = key in visited[i]
                visited[i].add(key)
        pos = np.asarray(info["pose"], np.float64)[:, :3]
        path[active] += np.linalg.norm(pos - pos_prev, axis=1)[active]
        pos_prev = pos
        for i, ep in enumerate(kept):
            if active[i]:
                ep.step(action[i].tolist() if not discrete else int(action[i]), r[i], done[i],
                        q[i].numpy() if q is not None else None)
                keep_state(ep, obs, i, info["pose"][i])
        bar.update(int((active & done).sum()))
        bar.set_postfix(step=steps, refresh=False)
        active &= ~done
    bar.close()
    wall = time.perf_counter() - t0
    success = flags.get("success", np.zeros(n, bool))
    draws = getattr(core, "domain_draws", None) or [None] * n      # each env's episode conditions (randomize=)
    episodes = [ep.end(ret[i], success[i], seed_split=split, index=i, **({"domain": draws[i]} if draws[i] else {}))
                for i, ep in enumerate(kept)]
    metrics = {"success_rate": float(success.mean()), "mean_return": float(ret.mean()),
               "mean_length": float(length.mean()), "control_hz": float(length.sum()) / max(wall, 1e-9)}
    for k, v in finals.items():
        metrics[k] = float(v.mean())
        metrics[f"{k}_std"] = float(v.std())
    if maxq_count:
        metrics["mean_max_q"] = maxq_sum / maxq_count
    if ref_steps:
        metrics["reference_sq_error"] = sum(ref_sq.values()) / ref_steps
        if len(ref_sq) > 1:
            metrics.update({f"reference_sq_error_{k}": v / ref_steps for k, v in ref_sq.items()})
    if discrete_state is not None:
        metrics["loop_rate"] = float(looped.mean())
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
        "metrics": metrics, "episodes": episodes, "steps_per_s": steps * n / max(wall, 1e-9),
        "settings": core.describe(), "camera_topic": core.camera_topic, "pose_topics": core.pose_topics,
    }


def eval_dir_name(perception: str | None, changes: list[str]) -> str:
    """The directory ``make eval`` writes into inside a run: ``eval[_<perception>][_<changes>]``."""
    name = f"eval_{perception}" if perception else "eval"
    tag = "_".join(c.replace("=", "-").replace("/", "-") for c in changes)
    return f"{name}_{tag}" if tag else name
