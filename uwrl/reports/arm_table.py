"""``make arm-table``: every arm agent of seed 002 on the test episodes of its task (A, B, C).

    python -m uwrl.cli.arm_table [--outputs outputs] [--out outputs/arm_table]

Rows per agent: random actions, the best constant action (``arm_random`` and ``arm_constant``
run agent A's task; both act blind, so the image noise of B would change nothing for them), the
seed-faithful DQN (``arm_dqn_<x>``), uwrl's RL agent (``arm_dqn_plus_<x>``), the DAgger student
distilled from the planner (``arm_distill_<x>``) and the privileged planner itself
(``arm_expert_<x>``, an upper bound: it reads the true state). Each from the newest finished run
of its experiment under ``--outputs`` (``metrics.json``, not marked failed, scored on the test
seeds); an experiment without one is a row naming the command that makes it. ``arm_dqn_plus_a_potential``
(uwrl's reward, the seed's early end off) is its own row under A.

Columns: test success rate (± its binomial standard error), the loop rate (test episodes that
revisit a joint state: a greedy policy's cycles; "–" for runs scored before it was reported),
mean episode length in steps, test episodes, the run's training frames and wall time (whole run, final evaluation included). A run
started from another (``algo.init_from``, ``init_from.json`` in its directory) names its source.
A run scored on other episodes than the seed's task of its agent (``conf/exp/arm_dqn_<x>.yaml``:
another noise, target motion, radius, step size, length, frames or image size) is listed without
numbers; another reward (which also moves the seed's "summed reward < -1 ends the episode" rule)
is marked on the row.

Writes ``table.md``, ``table.json`` and ``curves.png`` (validation success of each learning run
against frames and against wall time) into ``--out``.
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path

from uwrl.reports.runs import frames_text as _frames
from uwrl.reports.runs import wall_text as _wall

AGENTS = {"a": "A (ideal)", "b": "B (image noise)", "c": "C (noise, moving target)"}
# (experiment, "{x}": per agent; label)
METHODS = (("arm_random", "random actions"),
           ("arm_constant", "best constant action"),
           ("arm_dqn_{x}", "DQN as the seed trained it"),
           ("arm_dqn_plus_{x}", "uwrl RL (DQN+)"),
           ("arm_dqn_plus_a_potential", "uwrl RL (DQN+), uwrl's reward (not the seed's task)"),
           ("arm_distill_{x}", "distilled: DAgger student of the planner (pixels)"),
           ("arm_expert_{x}", "expert: shortest-path planner (true state, upper bound)"))
SEED_EXP = "arm_dqn_{x}"          # the experiment whose task settings define agent x's episodes
# task settings that fix the test episodes (starts, targets, their motion, images, limits)
EPISODE_KEYS = ("dtheta", "success_radius", "noise_std", "target_speed", "max_steps", "frame_stack",
                "image_size", "min_start_distance")
REWARD_KEYS = ("reward", "reward_scale", "success_bonus", "step_cost", "early_end")


def _agents_of(exp: str) -> tuple[str, ...]:
    return tuple(AGENTS) if "{x}" in exp else ("a",)


def latest_test_run(outputs: Path, exp: str) -> Path | None:
    """The newest finished run of ``exp`` (timestamped names sort) scored on the test seeds."""
    from uwrl.train.status import is_finished

    for run in sorted((Path(outputs) / exp).glob("*"), reverse=True):
        if is_finished(run):
            m = json.loads((run / "metrics.json").read_text())
            if m.get("eval/split", "test") == "test" and "eval/success_rate" in m:
                return run
    return None


def seed_task(agent: str) -> dict:
    """Agent ``agent``'s task settings as its seed experiment fixes them."""
    return dict(_seed_task(agent))


@functools.lru_cache(maxsize=None)
def _seed_task(agent: str) -> tuple:
    from omegaconf import OmegaConf

    from uwrl.config import compose_config

    return tuple(OmegaConf.to_container(compose_config([f"exp={SEED_EXP.format(x=agent)}"]).task, resolve=True).items())


def _label(exp: str, label: str, run: Path) -> str:
    if exp == "arm_constant" and (run / "config.yaml").is_file():
        from omegaconf import OmegaConf

        action = OmegaConf.load(run / "config.yaml").get("algo", {}).get("action")
        if action is not None:
            label += f" (action {', '.join(str(int(a)) if float(a).is_integer() else str(a) for a in action)})"
    return label


def _row(exp: str, label: str, run: Path | None, task: dict) -> dict:
    row = {"exp": exp, "label": label, "label_key": label, "run": None if run is None else str(run)}
    if run is None:
        row["missing"] = f"no run: make train EXP={exp}"
        return row
    m = json.loads((run / "metrics.json").read_text())
    ran = m.get("task", {})
    row["label"] = _label(exp, label, run)
    differ = [k for k in EPISODE_KEYS if k in ran and k in task and ran[k] != task[k]]
    if differ:
        row["missing"] = (f"{run} ran other episodes (" + ", ".join(f"{k}={ran[k]} for {task[k]}" for k in differ)
                          + f"): make train EXP={exp}")
        return row
    n = int(m.get("eval/episodes") or 0)
    p = float(m["eval/success_rate"])
    row.update({"success_rate": p, "success_se": math.sqrt(p * (1 - p) / n) if n else None,
                "loop_rate": m.get("eval/loop_rate"), "mean_steps": m.get("eval/mean_length"), "episodes": n, "frames": int(m.get("frames", 0)),
                "wall_s": float(m.get("wall_s", 0.0)),
                "reward": {k: ran[k] for k in REWARD_KEYS if k in ran and k in task and ran[k] != task[k]}})
    src = run / "init_from.json"
    if src.is_file():
        row["init_from"] = json.loads(src.read_text())
    return row


def build_table(outputs: Path) -> dict:
    """{agent: {"task": the seed's settings, "rows": [...]}}; every method has a row, a missing
    run included."""
    outputs = Path(outputs)
    out = {}
    for x in AGENTS:
        task = seed_task(x)
        rows = [_row(exp.format(x=x), label, latest_test_run(outputs, exp.format(x=x)), task)
                for exp, label in METHODS if x in _agents_of(exp)]
        out[x] = {"name": AGENTS[x], "task": {k: task.get(k) for k in (*EPISODE_KEYS, *REWARD_KEYS)}, "rows": rows}
    return {"agents": out}


def to_markdown(t: dict) -> str:
    lines = ["Seed 002 arm agents on the test seeds of their task (dtheta, radius, steps, frames as "
             "`conf/exp/arm_dqn_<x>.yaml`); success ± binomial standard error.", ""]
    for x, a in t["agents"].items():
        task = a["task"]
        lines += [f"**Agent {a['name']}**: noise {task['noise_std']} grey levels, target {task['target_speed']} m/step, "
                  f"radius {task['success_radius']} m, {task['max_steps']} steps, dtheta {task['dtheta']} rad, "
                  f"reward {task['reward']}", "",
                  "| method | test success | loop rate | mean steps | episodes | frames | wall | run |",
                  "|---|---:|---:|---:|---:|---:|---:|---|"]
        counts = [r["episodes"] for r in a["rows"] if "missing" not in r]
        usual = max(set(counts), key=counts.count) if counts else None
        for r in a["rows"]:
            if "missing" in r:
                lines.append(f"| {r['label']} | {r['missing']} | | | | | | |")
                continue
            label = r["label"]
            if r.get("reward"):
                label += " (reward " + ", ".join(f"{k}={v}" for k, v in r["reward"].items()) + ")"
            if r.get("init_from"):
                src = r["init_from"]
                label += f" (from {Path(src['run']).parent.name}, {_frames(src.get('frames', 0))} frames)"
            se = "" if r["success_se"] is None else f" ± {r['success_se']:.3f}"
            steps = "–" if r["mean_steps"] is None else f"{r['mean_steps']:.1f}"
            loops = "–" if r.get("loop_rate") is None else f"{r['loop_rate']:.2f}"
            n = f"{r['episodes']}" + (" ‡" if r["episodes"] != usual else "")
            lines.append(f"| {label} | {r['success_rate']:.3f}{se} | {loops} | {steps} | {n} | {_frames(r['frames'])} "
                         f"| {_wall(r['wall_s'])} | `{r['run']}` |")
        if any(c != usual for c in counts):
            lines += ["", f"‡ another number of test episodes than the other rows' {usual}: another draw of "
                          f"the same test seeds' distribution, not the same episodes."]
        lines.append("")
    return "\n".join(lines)


def plot_curves(t: dict, path: Path) -> bool:
    """Validation success of every learning row against frames and wall time (min); False when
    no row has a curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves, methods = [], [label for _, label in METHODS]
    for x, a in t["agents"].items():
        for r in a["rows"]:
            h = Path(r["run"]) / "history.json" if r.get("run") and "missing" not in r and r["frames"] else None
            if h is not None and h.is_file():
                pts = [p for p in json.loads(h.read_text()) if "eval/success_rate" in p]
                if pts:
                    curves.append((f"{x.upper()}: {r['exp']}", pts, methods.index(r["label_key"]), list(AGENTS).index(x)))
    if not curves:
        return False
    fig, (f_ax, w_ax) = plt.subplots(1, 2, figsize=(11, 3.8))
    for label, pts, method, agent in curves:        # colour: the method; line: the agent
        style = dict(color=f"C{method}", linestyle=("-", "--", ":")[agent], marker="o", ms=3, label=label)
        f_ax.plot([p["frames"] for p in pts], [p["eval/success_rate"] for p in pts], **style)
        w_ax.plot([p["wall_s"] / 60 for p in pts], [p["eval/success_rate"] for p in pts], **style)
    f_ax.set_xlabel("frames")
    w_ax.set_xlabel("wall time (min)")
    for ax in (f_ax, w_ax):
        ax.set_ylabel("validation success rate")
        ax.grid(alpha=0.3)
    f_ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
