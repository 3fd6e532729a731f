"""``make depth-table``: the depth methods on one test split, in the form of seed 000's Table 1.

    python -m uwrl.cli.depth_table [RUN_DIR ...] [--outputs outputs] [--out outputs/depth_table]

With no run directory, the latest finished run (one with ``metrics.json``) of each depth
experiment under ``--outputs`` (geonet_depth, geonet_odometry, monodepth_depth, supervised_depth). One row per
method and scaling: a monocular model gets two (per-image median scaling, the standard protocol,
and its fixed training-split scale, what its closed loop uses), a stereo or supervised model one
(metric, no scaling). Columns: ARD, SRD, RMSE, RMSE log, δ<1.25, δ<1.25², δ<1.25³, and the
training budget of each (steps × batch, epochs, minutes). The best value of each column is bold
in the markdown, and a second table gives ARD / RMSE / δ1 per water type. A run re-scored by
``make eval RUN=<run>`` (its ``eval/metrics.json``) shows those newer figures. Rows from
different test splits (another dataset, another config hash, another depth cap or frame
count) are refused: one table, one test split; with no run directory, each test split gets its own
table (the underwater and the quadrotor depth experiments score on different datasets).

Prints the table and writes ``table.md`` and ``table.json`` into ``--out``.
"""
from __future__ import annotations

import functools
import json
from pathlib import Path

from omegaconf import OmegaConf




@functools.lru_cache(maxsize=None)
def depth_experiments() -> tuple[str, ...]:
    """The experiments that train a depth model (``algo=perception``, a model whose output is depth);
    composed once per process (every shipped experiment's config: ~15 s)."""
    from uwrl.paths import known_options
    from uwrl.config import compose_config
    from uwrl.perception.models import MODELS

    out = []
    for exp in known_options("exp"):
        cfg = compose_config([f"exp={exp}"])
        model = MODELS.get(cfg.perception.name)
        if cfg.trainer.name == "perception" and model is not None and model.output_kind == "depth":
            out.append(exp)
    return tuple(out)

# (metrics key, column title, higher is better)
COLUMNS = (("abs_rel", "ARD", False), ("sq_rel", "SRD", False), ("rmse", "RMSE", False),
           ("rmse_log", "RMSE log", False), ("log10", "log10", False), ("a1", "δ<1.25", True), ("a2", "δ<1.25²", True),
           ("a3", "δ<1.25³", True))


def latest_runs(outputs: Path, experiments=None) -> list[Path]:
    """The newest finished run directory (metrics.json, not marked failed) of each experiment
    (default: every depth experiment; timestamped names sort)."""
    from uwrl.train.status import is_finished

    experiments = depth_experiments() if experiments is None else experiments
    runs = []
    for exp in experiments:
        done = sorted(p.parent for p in (outputs / exp).glob("*/metrics.json") if is_finished(p.parent))
        if done:
            runs.append(done[-1])
    return runs


def _load(run: Path) -> tuple[dict, dict]:
    m, c = run / "metrics.json", run / "config.yaml"
    if not m.is_file() or not c.is_file():
        raise FileNotFoundError(f"{run}: no metrics.json / config.yaml (fix: pass a finished run of "
                                f"{', '.join(depth_experiments())}, e.g. outputs/<exp>/<timestamp>)")
    metrics = json.loads(m.read_text())
    again = run / "eval" / "metrics.json"       # make eval RUN=<run> scored the same model.pt again (newer metrics)
    if again.is_file():
        metrics.update({k: v for k, v in json.loads(again.read_text()).items() if k.startswith("test/")})
    return metrics, OmegaConf.to_container(OmegaConf.load(c), resolve=True)


def _values(metrics: dict, prefix: str) -> dict:
    """The columns under ``prefix``, and ``per_water`` ({water: {column: value, "images": n}}) where
    the run was scored per water type (runs scored before uwrl did that have none)."""
    waters = sorted(k.split("/")[-2] for k in metrics if k.startswith(f"{prefix}/water/") and k.endswith("/abs_rel"))
    per_water = {w: {**{k: metrics.get(f"{prefix}/water/{w}/{k}") for k, _, _ in COLUMNS},
                     "images": metrics.get(f"test/water/{w}/images")} for w in waters}
    return {**{k: metrics.get(f"{prefix}/{k}") for k, _, _ in COLUMNS}, "per_water": per_water}


def rows_of(run: Path) -> tuple[list[dict], dict]:
    """The table rows of one run, and the identity of the test split it was scored on."""
    from uwrl.perception.models import MODELS

    metrics, cfg = _load(run)
    model = cfg.get("perception", {}).get("name")
    cls = MODELS.get(model)
    if cls is None or cls.output_kind != "depth" or "test/abs_rel" not in metrics:
        raise ValueError(f"{run}: not a finished depth run (perception={model}) "
                         f"(fix: pass runs of {', '.join(depth_experiments())})")
    s = metrics.get("task", {})
    minutes = metrics.get("wall_s", 0.0) / 60
    budget = {"steps": s.get("steps"), "batch_size": s.get("batch_size"), "samples": metrics.get("frames"),
              "epochs": s.get("epochs"), "minutes": round(minutes, 1), "bf16": s.get("bf16", False)}
    model, name, training = cls.describe(cfg["perception"])
    base = {"method": name, "model": model, "training": training, "run": str(run), "budget": budget,
            "budget_text": f"{budget['steps']} × {budget['batch_size']} ({budget['epochs']} ep, {minutes:.0f} min)"}
    rows = []
    if metrics.get("test/scaling") == "median":
        rows.append({**base, "scaling": "per-image median", **_values(metrics, "test")})
        if "test/fixed_scale/abs_rel" in metrics:
            rows.append({**base, "scaling": f"fixed ×{metrics['test/scale_factor']:.3g} (train split)",
                         **_values(metrics, "test/fixed_scale")})
    else:
        rows.append({**base, "scaling": "none (metric)", **_values(metrics, "test")})
    split = {"dataset": s.get("dataset"), "dataset_hash": metrics.get("test/dataset_hash"), "image": s.get("image"),
             "test_images": metrics.get("test/images"), "depth_range_m": metrics.get("test/depth_range_m")}
    return rows, split


def build_table(runs: list[Path]) -> dict:
    if not runs:
        raise FileNotFoundError(f"no finished depth runs found (fix: make train EXP=<one of {', '.join(depth_experiments())}>, "
                                "or pass run directories)")
    rows, splits = [], []
    for run in runs:
        r, split = rows_of(Path(run))
        rows += r
        splits.append((run, split))
    first = splits[0][1]
    for run, split in splits[1:]:
        if split != first:
            diff = ", ".join(f"{k}: {first.get(k)} vs {split.get(k)}" for k in first if first.get(k) != split.get(k))
            raise ValueError(f"{run} was scored on another test split than {splits[0][0]} ({diff}) "
                             f"(fix: train every method with the same dataset=)")
    return {"test_split": first, "columns": [c for _, c, _ in COLUMNS], "rows": rows}


def build_tables(runs: list[Path]) -> list[dict]:
    """One table per test split (the default set: each depth experiment's newest run, whose datasets
    differ, e.g. the underwater and the quadrotor ones), in the order of their first run."""
    if not runs:
        return [build_table(runs)]
    groups: dict[str, list[Path]] = {}
    for run in runs:
        groups.setdefault(json.dumps(rows_of(Path(run))[1], sort_keys=True, default=str), []).append(run)
    return [build_table(g) for g in groups.values()]


def _best(rows: list[dict]) -> dict[str, float]:
    return {k: (max if hi else min)(r[k] for r in rows if r[k] is not None) for k, _, hi in COLUMNS
            if any(r[k] is not None for r in rows)}


def _fmt(v) -> str:
    return "–" if v is None else f"{v:.3f}"


def to_markdown(table: dict) -> str:
    s = table["test_split"]
    lo, hi = s["depth_range_m"] or (None, None)
    lines = [f"Quantitative results of monocular depth estimation (the form of seed 000's Table 1): test split of "
             f"{s['dataset']} ({s['test_images']} frames, {s['image']}, depth in ({lo:g}, {hi:g}) m, config "
             f"{s['dataset_hash']}). Lower is better for ARD, SRD, RMSE, RMSE log; higher for δ.", "",
             "| Method | Training | Scaling | " + " | ".join(c for _, c, _ in COLUMNS) + " | Budget (steps × batch) |",
             "|---|---|---|" + "---:|" * len(COLUMNS) + "---|"]
    best = _best(table["rows"])
    for r in table["rows"]:
        cells = [f"**{r[k]:.3f}**" if r[k] is not None and r[k] == best.get(k) and len(table["rows"]) > 1 else _fmt(r[k])
                 for k, _, _ in COLUMNS]
        lines.append(f"| {r['method']} | {r['training']} | {r['scaling']} | " + " | ".join(cells) + f" | {r['budget_text']} |")
    lines += _per_water_markdown(table["rows"])
    lines += ["", "Runs: " + "; ".join(sorted({r["run"] for r in table["rows"]}))]
    return "\n".join(lines) + "\n"


PER_WATER = (("abs_rel", "ARD"), ("rmse", "RMSE"), ("a1", "δ1"))


def _per_water_markdown(rows: list[dict]) -> list[str]:
    """ARD / RMSE / δ1 of each row in each water type (the water bounds how far anything can be seen)."""
    waters = sorted({w for r in rows for w in r.get("per_water", {})})
    if not waters:
        return []
    images = {w: next(r["per_water"][w]["images"] for r in rows if w in r.get("per_water", {})) for w in waters}
    head = " | ".join(f"{w} {c}" if i == 0 else c for w in waters for i, (_, c) in enumerate(PER_WATER))
    out = ["", "Per water type (test frames: " + ", ".join(f"{w} {images[w]}" for w in waters) + "):", "",
           f"| Method | Scaling | {head} |", "|---|---|" + "---:|" * (len(waters) * len(PER_WATER))]
    for r in rows:
        pw = r.get("per_water", {})
        cells = [_fmt(pw[w][k]) if w in pw else "–" for w in waters for k, _ in PER_WATER]
        out.append(f"| {r['method']} | {r['scaling']} | " + " | ".join(cells) + " |")
    return out


def to_text(table: dict) -> str:
    labels = [f"{r['method']} [{r['scaling']}]" for r in table["rows"]]
    w = max(len(x) for x in labels)
    head = f"  {'method [scaling]'.ljust(w)}  " + "  ".join(f"{c:>8}" for _, c, _ in COLUMNS) + "  budget (steps x batch)"
    out = [head, "  " + "-" * (len(head) - 2)]
    for label, r in zip(labels, table["rows"]):
        out.append(f"  {label.ljust(w)}  " + "  ".join(f"{_fmt(r[k]):>8}" for k, _, _ in COLUMNS) + f"  {r['budget_text']}")
    s = table["test_split"]
    return (f"depth on the test split of {s['dataset']} ({s['test_images']} frames, {s['image']}, "
            f"depth range {s['depth_range_m']} m)\n" + "\n".join(out))
