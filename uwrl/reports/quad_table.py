"""``make quad-table``: every seed-003 closed-loop pipeline on the same forest test scenes.

    python -m uwrl.cli.quad_table [--outputs outputs] [--out outputs/quad_table]

Rows (issue 16 §6): straight ahead, the oracle map expert, the depth planner on ground-truth and on
predicted depth, WPNet RGB-D on ground-truth depth, WPNet depth / RGB-D / RGB-D + frame stack on
predicted depth, and PPO on depth (trained on ground-truth depth; scored on it and, through ``make
eval --perception supervised_depth``, on predicted depth). Each from the newest finished run of its
experiment under ``--outputs`` scored on the test scenes (among those scored on the most episodes;
``metrics.json``, not marked failed); an experiment without one is a row naming the command that
makes it (and the runs its checkpoints come from). A run whose episodes differ from the reference
row's (straight ahead, else the first present: another scene, start, airframe, rates or time limit)
is listed without numbers.

Columns: collision-free distance (path flown before the first contact, mean ± std, m), distance made
good (m), success and collision rates, mean speed (m/s), min clearance (m), the loop rate (policy
steps per wall-clock second of the batched evaluation: render + perception + policy + physics) and
the training budget (frames, wall); the collision-free distance over straight ahead's and over the
ground-truth-depth planner's (issue 16 §11), each only on the same number of test episodes.

A second table is seed 003's WPNet table (its three columns: depth only, RGB-D, RGB-D + frame stack) on
the waypoint dataset's test split, from the newest finished ``quad_wpnet_*`` runs: Eq. 5's loss (the two
branches' MSEs summed), its xyz (m²) and quaternion parts, position RMSE, yaw error, and the loss of the
straight-ahead waypoint on the same labels with the ratio to it.

Writes ``table.md``, ``table.json``, ``distances.png`` (collision-free distance ± std and the
success / collision rates per row) and ``wpnet_curves.png`` (each WPNet's training and validation loss
against samples, beside the straight-ahead label's: seed 003's Figs. 4-5) into ``--out``.
"""
from __future__ import annotations

import functools
import json
from pathlib import Path

from uwrl.reports.runs import frames_text, latest_run, wall_text
from uwrl.train.evaluate import eval_dir_name

# evaluation dir of the PPO run re-scored on the depth net's prediction: the depth net reads RGB, which the
# raycast renderer PPO trains on does not draw, on the textured forest the net was trained on:
#   make eval RUN=<quad_ppo_depth run> ARGS="--perception supervised_depth --checkpoint latest:quad_depth
#     --set task.observation=both --set sim.renderer=pybullet --set sim.scene.texture=true"
PREDICTED_CHANGES = ("task.observation=both", "sim.renderer=pybullet", "sim.scene.texture=true")
ON_PREDICTED = "<on predicted depth>"        # a row's evaluation: on_predicted()'s directory


@functools.lru_cache(maxsize=None)
def on_predicted() -> str:
    """The evaluation directory ``make eval`` writes for ON_PREDICTED (the depth net quad_depth trains)."""
    from uwrl.config import compose_config

    return eval_dir_name(compose_config(["exp=quad_depth"]).perception.name, list(PREDICTED_CHANGES))
# (experiment, evaluation dir inside its run ("": its own), label, pipeline)
ROWS = (("quad_straight", "", "straight ahead", "a waypoint 1.5 m ahead every 0.25 s"),
        ("quad_expert", "", "oracle map expert, privileged", "scene footprints + true pose -> wavefront -> waypoint"),
        ("quad_depth_planner", "", "planner on ground-truth depth", "sim depth -> candidate fan at 1.5 m -> waypoint"),
        ("quad_depth_planner_pred", "", "planner on predicted depth", "RGB -> depth net -> candidate fan -> waypoint"),
        ("quad_waypoint_gtdepth", "", "WPNet RGB-D on ground-truth depth", "RGB + sim depth -> WPNet -> controller"),
        ("quad_waypoint_depth_only", "", "WPNet depth on predicted depth", "RGB -> depth net -> WPNet (depth)"),
        ("quad_waypoint", "", "WPNet RGB-D on predicted depth (seed 003)", "RGB -> depth net -> WPNet (RGB-D)"),
        ("quad_waypoint_rgbd_fs", "", "WPNet RGB-D + frame stack on predicted depth",
         "RGB -> depth net -> WPNet (RGB-D, 3 frames)"),
        ("quad_ppo_depth", "", "PPO on depth (beyond the seed)", "sim depth 64x48 -> PPO -> velocity commands"),
        ("quad_ppo_depth", ON_PREDICTED, "PPO on depth, scored on predicted depth", "RGB -> depth net -> PPO"))
STRAIGHT, PLANNER = "quad_straight", "quad_depth_planner"
# (metrics key, column, format, has a std)
COLUMNS = (("collision_free_distance", "collision-free (m)", "{:.1f}", True),
           ("distance_made_good", "made good (m)", "{:.1f}", True),
           ("success_rate", "success", "{:.2f}", False), ("collision_rate", "collision", "{:.2f}", False),
           ("mean_speed", "speed (m/s)", "{:.2f}", False), ("min_clearance", "min clearance (m)", "{:.3f}", True),
           ("reference_sq_error", "vs expert (Eq. 5)", "{:.3f}", False),
           ("control_hz", "loop (Hz)", "{:.1f}", False))
# settings (metrics.json "task") that fix the episodes: world, starts, vehicle, rates, length; the
# action interface (task, policy_hz) may differ between rows (PPO flies velocity commands at 12 Hz)
EPISODE_KEYS = ("scene", "start_east", "start_yaw_deg", "altitude", "time_limit", "max_altitude", "escape_behind",
                "airframe", "physics_hz", "control_hz")
APPEARANCE = ("texture", "texture_tile")     # scene keys that change no geometry


@functools.lru_cache(maxsize=None)
def _needs(exp: str) -> tuple[str, ...]:
    """The experiments whose newest runs ``exp``'s config loads (``latest:<exp>`` checkpoints)."""
    from omegaconf import OmegaConf

    from uwrl.config import compose_config

    found: list[str] = []

    def walk(v) -> None:
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, str) and v.startswith("latest:") and v[7:] not in found:
            found.append(v[7:])

    walk(OmegaConf.to_container(compose_config([f"exp={exp}"]), resolve=False))
    return tuple(found)


def _missing(exp: str, sub: str, outputs: Path) -> str:
    if sub:
        run = latest_run(outputs, exp, "", split="test")
        target = f"RUN={run}" if run is not None else f"RUN=<a finished {exp} run: make train EXP={exp}>"
        from uwrl.config import compose_config

        depth = compose_config(["exp=quad_depth"]).perception.name      # the depth net quad_depth trains
        return (f"no run: make eval {target} ARGS=\"--perception {depth} --checkpoint latest:quad_depth "
                f"{' '.join('--set ' + c for c in PREDICTED_CHANGES)}\"")
    from uwrl.paths import CONF_DIR

    if not (CONF_DIR / "exp" / f"{exp}.yaml").is_file():
        return f"no run: make train EXP={exp} (conf/exp/{exp}.yaml not written yet)"
    needs = [n for n in _needs(exp) if latest_run(outputs, n) is None]
    first = "".join(f"make train EXP={n}" + ("" if (CONF_DIR / "exp" / f"{n}.yaml").is_file() else " (not written yet)")
                    + ", then " for n in needs)
    return f"no run: {first}make train EXP={exp}"


def _episode_settings(task: dict) -> dict:
    out = {k: task.get(k) for k in EPISODE_KEYS}
    if isinstance(out["scene"], dict):
        out["scene"] = {k: v for k, v in out["scene"].items() if k not in APPEARANCE}
    return out


def _row(outputs: Path, exp: str, sub: str, label: str, pipeline: str) -> dict:
    row = {"exp": exp, "label": label, "pipeline": pipeline, "run": None}
    sub = on_predicted() if sub == ON_PREDICTED else sub
    run = latest_run(outputs, exp, sub, split="test")
    if run is None:
        row["missing"] = _missing(exp, sub, outputs)
        return row
    m = json.loads((run / sub / "metrics.json").read_text())
    base = json.loads((run / "metrics.json").read_text()) if sub else m
    if m.get("eval/collision_free_distance") is None:
        raise ValueError(f"{run / sub / 'metrics.json'}: no eval/collision_free_distance "
                         f"(fix: a run of the quadrotor experiments, make train EXP={exp})")
    task = m.get("task") or base.get("task") or {}
    row.update({"run": str(run / sub) if sub else str(run), "episodes": int(m.get("eval/episodes") or 0),
                "frames": int(base.get("frames", 0)), "wall_s": float(base.get("wall_s", 0.0)),
                "task": task, "episode_settings": _episode_settings(task)})
    for k, _, _, std in COLUMNS:
        row[k] = m.get(f"eval/{k}")
        if std:
            row[f"{k}_std"] = m.get(f"eval/{k}_std")
    return row


# seed 003's WPNet table: (experiment, column title)
WPNETS = (("quad_wpnet_depth", "depth"), ("quad_wpnet_rgbd", "RGB-D"), ("quad_wpnet_rgbd_fs", "RGB-D + frame stack"))
# (test metric, row title, format)
WPNET_METRICS = (("loss", "loss (Eq. 5)", "{:.4f}"), ("mse_xyz", "MSE xyz (m²)", "{:.4f}"),
                 ("mse_quat", "MSE quaternion", "{:.5f}"), ("position_rmse_m", "position RMSE (m)", "{:.3f}"),
                 ("yaw_error_deg", "yaw error (°)", "{:.2f}"), ("straight_loss", "straight-ahead label's loss", "{:.4f}"),
                 ("loss_over_straight", "loss / straight-ahead's", "{:.2f}"))


def wpnet_columns(outputs: Path) -> list[dict]:
    """One column per WPNet input: its newest finished training run's test metrics and curves."""
    cols = []
    for exp, title in WPNETS:
        col = {"exp": exp, "title": title, "run": None}
        run = latest_run(outputs, exp)
        if run is None:
            col["missing"] = f"make train EXP={exp}"
        else:
            m = json.loads((run / "metrics.json").read_text())
            hist = json.loads((run / "history.json").read_text()) if (run / "history.json").is_file() else []
            col.update({"run": str(run), "frames": int(m.get("frames", 0)), "wall_s": float(m.get("wall_s", 0.0)),
                        "test_images": m.get("test/images"), **{k: m.get(f"test/{k}") for k, _, _ in WPNET_METRICS},
                        "curves": {k: [(r["frames"], r[k]) for r in hist if k in r]
                                   for k in ("train/loss", "val/loss", "val/straight_loss")}})
        cols.append(col)
    return cols


def build_table(outputs: Path) -> dict:
    """{"task": the reference row's settings, "rows": [...]}; every pipeline has a row, a missing run
    included."""
    outputs = Path(outputs)
    rows = [_row(outputs, *r) for r in ROWS]
    present = [r for r in rows if "missing" not in r]
    ref = next((r for r in present if r["exp"] == STRAIGHT), present[0] if present else None)
    for r in present:
        if r is ref:
            continue
        differ = [k for k in EPISODE_KEYS if r["episode_settings"][k] != ref["episode_settings"][k]]
        if differ:
            r["missing"] = (f"{r['run']} ran other episodes than {ref['run']} (differs in {', '.join(differ)}): "
                            f"make train EXP={r['exp']} with the shared quad_forest_closed_loop settings")
            for k, _, _, std in COLUMNS:
                r.pop(k)
                r.pop(f"{k}_std", None)
    by = {r["exp"]: r for r in rows if "missing" not in r and r["run"] and not r["run"].endswith(on_predicted())}
    for r in rows:
        if "missing" in r:
            continue
        for key, exp in (("vs_straight", STRAIGHT), ("vs_planner", PLANNER)):
            other = by.get(exp)
            same = other is not None and other["episodes"] == r["episodes"] and other["collision_free_distance"]
            r[key] = r["collision_free_distance"] / other["collision_free_distance"] if same else None
    return {"task": None if ref is None else ref["task"], "rows": rows, "waypoint_nets": wpnet_columns(outputs)}


def _settings_line(task: dict | None) -> str:
    if not task:
        return "No finished run yet: the rows below name the commands."
    sc = task.get("scene") or {}
    lo, hi = sc.get("trunk_radius", [None, None])
    return (f"Task (the reference row's `metrics.json`): {task.get('airframe')}, physics {task.get('physics_hz'):g} Hz, "
            f"control {task.get('control_hz'):g} Hz, camera {task.get('camera')}; {sc.get('kind')} "
            f"{sc.get('length'):g} × {sc.get('width'):g} m, trunks r {lo}–{hi} m at {sc.get('density'):g} per "
            f"100 m², gaps ≥ {sc.get('min_gap'):g} m; start east ±{task.get('start_east'):g} m, heading "
            f"±{task.get('start_yaw_deg'):g}°, {task.get('altitude'):g} m up; {task.get('goal')}; "
            f"{task.get('time_limit'):g} s; end on contact or escape. Actions of the reference row: "
            f"{task.get('actions')}.")


def _cell(r: dict, k: str, f: str, std: bool) -> str:
    v = r.get(k)
    if v is None:
        return "–"
    s = f.format(v)
    if std and r.get(f"{k}_std") is not None:
        s += " ± " + f.format(r[f"{k}_std"])
    return s


def to_markdown(t: dict) -> str:
    cols = [c for _, c, _, _ in COLUMNS]
    lines = ["Seed 003 closed loop on the same forest test scenes for every row (issue 16 §6).", "",
             _settings_line(t["task"]), "",
             "| pipeline | " + " | ".join(cols) + " | × straight | × GT planner | episodes | training | run |",
             "|---|" + "---:|" * (len(cols) + 4) + "---|"]
    counts = [r["episodes"] for r in t["rows"] if "missing" not in r]
    usual = max(set(counts), key=counts.count) if counts else None
    for r in t["rows"]:
        name = f"{r['label']} ({r['pipeline']})"
        if "missing" in r:
            lines.append(f"| {name} | {r['missing']} |" + " |" * (len(cols) + 4))
            continue
        cells = [_cell(r, k, f, std) for k, _, f, std in COLUMNS]
        ratios = ["–" if r[k] is None else f"{r[k]:.2f}" for k in ("vs_straight", "vs_planner")]
        n = f"{r['episodes']}" + (" ‡" if r["episodes"] != usual else "")
        train = f"{frames_text(r['frames'])} frames, {wall_text(r['wall_s'])}" if r["frames"] else \
            f"none (evaluation {wall_text(r['wall_s'])})"
        lines.append(f"| {name} | " + " | ".join(cells + ratios) + f" | {n} | {train} | `{r['run']}` |")
    if any(c != usual for c in counts):
        lines += ["", f"‡ another number of test episodes than the other rows' {usual}: its ratios are left out."]
    lines += wpnet_markdown(t.get("waypoint_nets") or wpnet_columns(Path("/nonexistent")))
    return "\n".join(lines) + "\n"


def wpnet_markdown(cols: list[dict]) -> list[str]:
    lines = ["", "WPNet on the waypoint dataset's test split (seed 003's table; the seed: 1.89e5 depth only, 0.38e5 "
             "RGB-D, units unstated, so only the order compares):", "",
             "| | " + " | ".join(c["title"] for c in cols) + " |", "|---|" + "---:|" * len(cols)]
    for k, title, f in WPNET_METRICS:
        lines.append(f"| {title} | " + " | ".join("–" if c.get(k) is None else f.format(c[k]) for c in cols) + " |")
    lines.append("| training | " + " | ".join(f"no run: {c['missing']}" if "missing" in c else
                                             f"{frames_text(c['frames'])} samples, {wall_text(c['wall_s'])}"
                                             for c in cols) + " |")
    runs = [c["run"] for c in cols if c["run"]]
    return lines + ([f"", "Runs: " + "; ".join(f"`{r}`" for r in runs)] if runs else [])


def plot_wpnet_curves(cols: list[dict], path: Path) -> bool:
    """Each WPNet's training and validation loss against samples seen (and the straight-ahead label's
    validation loss, dashed); False when no WPNet run exists."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    have = [c for c in cols if c["run"] and any(c["curves"].values())]
    if not have:
        return False
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, c in enumerate(have):
        for key, style, label in (("train/loss", ":", "train"), ("val/loss", "-", "val"),
                                  ("val/straight_loss", "--", "straight ahead, val")):
            pts = c["curves"].get(key) or []
            if pts:
                ax.plot(*zip(*pts), style, color=f"C{i}", label=f"{c['title']}: {label}", alpha=0.5 if key == "train/loss" else 1.0)
    ax.set_xlabel("training samples")
    ax.set_ylabel("loss (Eq. 5)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def plot_distances(t: dict, path: Path) -> bool:
    """Collision-free distance ± std and success / collision rate of every row with numbers; False
    when no row has any."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    plot_wpnet_curves(t.get("waypoint_nets") or [], Path(path).with_name("wpnet_curves.png"))
    rows = [r for r in t["rows"] if "missing" not in r]
    if not rows:
        return False
    y = np.arange(len(rows))
    fig, (d_ax, s_ax) = plt.subplots(1, 2, figsize=(11, 0.45 * len(rows) + 1.6), sharey=True)
    d_ax.barh(y, [r["collision_free_distance"] for r in rows],
              xerr=[r.get("collision_free_distance_std") or 0.0 for r in rows], color="C0", capsize=3)
    d_ax.set_xlabel("collision-free distance (m)")
    s_ax.barh(y - 0.2, [r["success_rate"] or 0.0 for r in rows], height=0.4, color="C2", label="success")
    s_ax.barh(y + 0.2, [r["collision_rate"] or 0.0 for r in rows], height=0.4, color="C3", label="collision")
    s_ax.set_xlabel("rate")
    s_ax.set_xlim(0, 1)
    s_ax.legend(fontsize=7)
    d_ax.set_yticks(y, [r["label"] for r in rows], fontsize=7)
    d_ax.invert_yaxis()
    for ax in (d_ax, s_ax):
        ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
