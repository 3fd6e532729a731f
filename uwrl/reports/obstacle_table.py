"""``make obstacle-table``: every closed-loop pipeline on the same test episodes of the obstacle field.

    python -m uwrl.cli.obstacle_table [--outputs outputs] [--out outputs/obstacle_table]

Rows: the latest finished run (one with ``metrics.json``, or the evaluation the row reads) of each obstacle experiment under
``--outputs`` — the d3qn variants (CtrlNet on simulator depth, on GeoNet depth, on raw RGB),
the d3qn-on-simulator-depth policy evaluated on GeoNet depth (``make eval RUN=<its run>
ARGS="--perception geonet --set sim.scene.texture=true"``, read from
``<run>/eval_geonet_sim.scene.texture-true/``, else ``<run>/eval_geonet/``), transmission escape, the privileged
expert (``obstacle_expert``: the scene's map and the true pose, an upper bound), its DAgger students
(``obstacle_distill_depth``, ``obstacle_distill_rgb``: the camera alone), the depth student
fine-tuned by DQN (``obstacle_distill_depth_rl``) and the two
baselines (straight ahead, random). Columns: distance made good (mean ± std, m), collision rate,
success rate (crossed the field), mean return, control rate (vehicle steps per wall-clock
second of the whole loop in the batched evaluation: render + perception + policy), and the
training budget (a run started from another, ``init_from.json`` in its directory, names the
source and its frames). Rows scored on other test episodes (another task setting or count) are refused;
textured scenes (``sim.scene.texture``, what GeoNet is trained on) count as the same episodes, their
geometry being identical, and are marked.

Writes ``table.md``, ``table.json`` and ``reward_curves.png`` (training return of each d3qn run
against frames and wall time) into ``--out``.
"""
from __future__ import annotations

import json
from pathlib import Path

from uwrl.reports.runs import latest_run
from uwrl.train.evaluate import eval_dir_name

# (experiment, evaluation dirs inside its run (the first present), row label, pipeline)


def _on_the_model_of(exp: str):
    """The evaluation dirs of a run re-scored with ``exp``'s perception model in its loop
    (``make eval ARGS="--perception <that model>"``, textured scenes first)."""
    def subs() -> tuple[str, str]:
        from uwrl.config import compose_config

        name = compose_config([f"exp={exp}"]).perception.name
        return eval_dir_name(name, ["sim.scene.texture=true"]), eval_dir_name(name, [])

    return subs


_ON_GEONET = _on_the_model_of("d3qn_monodepth")
ROWS = (("d3qn_simdepth", "", "d3qn (a) simulator depth", "sim depth -> CtrlNet"),
        ("d3qn_simdepth_progress", "", "d3qn (a), progress reward (beyond the seed; return in m)",
         "sim depth -> CtrlNet"),
        ("d3qn_simdepth_raycast_90min", "", "d3qn (a) on raycast depth, 90-minute budget", "sim depth (raycast) -> CtrlNet"),
        ("d3qn_monodepth", "", "d3qn (b) GeoNet depth (seed 000)", "RGB -> GeoNet -> CtrlNet"),
        ("d3qn_simdepth", _ON_GEONET, "d3qn (a) evaluated on GeoNet depth", "RGB -> GeoNet -> CtrlNet(a)"),
        ("d3qn_rgb", "", "d3qn (c) raw RGB (ablation)", "RGB -> CtrlNet"),
        ("transmission_escape", "", "transmission escape (seed 001)", "RGB -> transmission CNN -> escape -> P"),
        ("obstacle_expert", "", "expert (privileged map)", "scene map + true pose -> wavefront -> action rollouts"),
        ("obstacle_distill_depth", "", "DAgger student of the expert, depth", "sim depth (raycast) -> obstacle CNN"),
        ("obstacle_distill_depth_90min", "", "DAgger student of the expert, depth, 90-minute budget",
         "sim depth (raycast) -> obstacle CNN"),
        ("obstacle_distill_depth_rl", "", "DQN fine-tuned from the depth student", "sim depth (raycast) -> obstacle CNN"),
        ("obstacle_distill_rgb", "", "DAgger student of the expert, RGB", "RGB -> obstacle CNN"),
        ("obstacle_straight", "", "straight ahead", "constant 0.6 m/s"),
        ("obstacle_random", "", "random actions", "uniform over the 10 actions"))
# (metrics key, column, format)
COLUMNS = (("distance_made_good", "made good (m)", "{:.2f}"), ("collision_rate", "collision", "{:.2f}"),
           ("success_rate", "crossed", "{:.2f}"), ("mean_return", "return", "{:.2f}"),
           ("control_hz", "control (Hz)", "{:.0f}"))
# task settings that must agree between rows (the same test episodes)
SAME_TASK = ("control_hz", "physics_hz", "max_steps", "scene", "camera", "water", "success_distance_m")
APPEARANCE = ("texture", "texture_tile", "texture_margin")   # scene keys that change no geometry


def _pose_source(run: Path, sub: str, m: dict) -> str | None:
    """GeoNet's pose source for the depth a row's policy saw: ``make eval --perception`` records it; a
    training run (``sub`` "") names its checkpoint in its config."""
    if "eval/perception_pose_source" in m or sub or not (run / "config.yaml").is_file():
        return m.get("eval/perception_pose_source")
    from omegaconf import OmegaConf

    from uwrl.perception.checkpoint import provenance

    p = OmegaConf.load(run / "config.yaml").get("perception", {})
    if p.get("name") in (None, "none") or not p.get("checkpoint"):
        return None
    return provenance(p["name"], p["checkpoint"]).get("eval/perception_pose_source")


def _row(run: Path, subs: str | tuple[str, ...], label: str, pipeline: str) -> dict | None:
    subs = (subs,) if isinstance(subs, str) else subs
    sub = next((d for d in subs if (run / d / "metrics.json").is_file()), None)   # "": the run itself
    if sub is None:
        return None
    path = run / sub / "metrics.json"
    m = json.loads(path.read_text())
    base = json.loads((run / "metrics.json").read_text())
    task = {k: m.get("task", base.get("task", {})).get(k) for k in SAME_TASK}
    scene = dict(task.get("scene") or {})
    textured = bool(scene.get("texture", False))
    if task.get("scene") is not None:
        task["scene"] = {k: v for k, v in scene.items() if k not in APPEARANCE}
    if _pose_source(run, sub, m) == "odometry":   # geonet_odometry's model
        label = label.replace("GeoNet depth (seed 000)", "GeoNet depth (beyond seed 000)").replace(
            "GeoNet depth", "GeoNet-with-navigation-poses depth")
    row = {"label": label, "pipeline": pipeline + (", textured scenes" if textured else ""),
           "run": str(run / sub), "textured": textured,
           "episodes": m.get("eval/episodes"),
           "distance_made_good_std": m.get("eval/distance_made_good_std"),
           "frames": base.get("frames", 0), "train_minutes": round(base.get("wall_s", 0.0) / 60, 1),
           "task": task}
    if (run / "init_from.json").is_file():
        row["init_from"] = json.loads((run / "init_from.json").read_text())
    for k, _, _ in COLUMNS:
        row[k] = m.get(f"eval/{k}")
    if row["distance_made_good"] is None:
        raise ValueError(f"{path}: no eval/distance_made_good (fix: a run of the obstacle experiments)")
    return row


def build_table(outputs: Path) -> dict:
    rows = []
    for exp, sub, label, pipeline in ROWS:
        sub = sub() if callable(sub) else sub
        run = latest_run(outputs, exp, sub)
        if run is not None:
            r = _row(run, sub, label, pipeline)
            if r is not None:
                rows.append(r)
    if not rows:
        raise FileNotFoundError(f"no finished obstacle runs under {outputs} (fix: make train EXP=obstacle_straight, "
                                f"EXP=d3qn_simdepth, ...; see README)")
    first = rows[0]["task"]
    for r in rows[1:]:
        if r["task"] != first:
            diff = [k for k in SAME_TASK if r["task"].get(k) != first.get(k)]
            raise ValueError(f"{r['run']} ran other test episodes than {rows[0]['run']} (differs in {', '.join(diff)}) "
                             f"(fix: rerun it with the shared obstacle_closed_loop settings)")
    straight = next((r for r in rows if r["label"] == "straight ahead"), None)
    for r in rows:      # a ratio only on the same episodes (a row scored on fewer test scenes has none)
        same = straight is not None and r["episodes"] == straight["episodes"]
        r["vs_straight"] = r["distance_made_good"] / straight["distance_made_good"] if same else None
    return {"task": first, "rows": rows}


def to_markdown(t: dict) -> str:
    task = t["task"]
    lines = [f"Closed loop in the obstacle field, the same test episodes for every row (control {task['control_hz']} Hz, "
             f"{task['max_steps']} steps, camera {task['camera']}, water {task['water']}, the field's north edge "
             f"{task['success_distance_m']} m ahead).", "",
             "| pipeline | " + " | ".join(c for _, c, _ in COLUMNS) + " | × straight | training |",
             "|---|" + "---:|" * (len(COLUMNS) + 1) + "---|"]
    for r in t["rows"]:
        cells = []
        for k, _, f in COLUMNS:
            v = r[k]
            cell = "–" if v is None else f.format(v)
            if k == "distance_made_good" and r.get("distance_made_good_std") is not None:
                cell += f" ± {r['distance_made_good_std']:.2f}"
            cells.append(cell)
        vs = "–" if r["vs_straight"] is None else f"{r['vs_straight']:.2f}"
        train = f"{r['frames']} frames, {r['train_minutes']} min" if r["frames"] else "none"
        if r.get("init_from"):
            src = r["init_from"]
            train += f" from {Path(src['run']).parent.name} ({src.get('frames', 0)} frames)"
        lines.append(f"| {r['label']} ({r['pipeline']}) | " + " | ".join(cells) + f" | {vs} | {train} |")
    lines += ["", "Runs: " + "; ".join(r["run"] for r in t["rows"])]
    return "\n".join(lines) + "\n"


def plot_rewards(t: dict, path: Path) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [(r["label"], Path(r["run"])) for r in t["rows"] if r["frames"] and (Path(r["run"]) / "history.json").is_file()]
    if not runs:
        return False
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.4))
    for label, run in runs:
        h = [x for x in json.loads((run / "history.json").read_text()) if "train/episode_return" in x]
        a.plot([x["frames"] for x in h], [x["train/episode_return"] for x in h], label=label)
        b.plot([x["wall_s"] / 60 for x in h], [x["train/episode_return"] for x in h], label=label)
    a.set_xlabel("frames")
    b.set_xlabel("wall time (min)")
    for ax in (a, b):
        ax.set_ylabel("training episode return (last 100)")
        ax.grid(alpha=0.3)
    a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
