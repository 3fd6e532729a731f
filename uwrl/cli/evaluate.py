"""``make eval RUN=<run dir>``: evaluation without exploration (greedy / mean action) of the
run's last checkpoint on the test seeds and the experiment's scenarios, into
``<run dir>/eval/`` (metrics.json, table.md, and run.mcap for ``make replay``)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uwrl.cli.common import USER_ERRORS, fail


def evaluate_run(run_dir: Path, episodes: int | None = None, split: str = "test") -> dict:
    import torch
    from omegaconf import OmegaConf

    from uwrl.build import make_algo, make_core, make_env
    from uwrl.train.loop import evaluate_final
    from uwrl.train.run import Run, print_table

    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"{cfg_path} missing (fix: RUN must be a run directory made by make train)")
    cfg = OmegaConf.load(cfg_path)
    state = Run.load(run_dir)
    torch.set_num_threads(cfg.threads or 1)
    n = episodes or cfg.trainer.final_eval_episodes
    algo = make_algo(cfg, make_env(cfg, 1, seed=cfg.seed))
    algo.load_state_dict(state["algo"])
    out_dir = run_dir / "eval"
    out_dir.mkdir(exist_ok=True)
    rec = Run(out_dir, cfg)
    metrics = evaluate_final(cfg, rec, algo.act_greedy, int(state["frames"]), n, split)
    rec.close()
    settings = make_core(cfg, 1, seed=0).describe()
    metrics.update({"eval/split": split, "eval/episodes": n, "checkpoint_frames": int(state["frames"])})
    (out_dir / "metrics.json").write_text(json.dumps({**metrics, "task": settings}, indent=2))
    lines = ["| metric | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in metrics.items()]
    lines.append("\ntask: " + ", ".join(f"{k}={v}" for k, v in settings.items()))
    (out_dir / "table.md").write_text("\n".join(lines) + "\n")
    print_table(f"{cfg.exp_name}: {n} {split} episodes without exploration of {run_dir}", metrics, settings)
    print(f"written: {out_dir / 'metrics.json'}, {out_dir / 'table.md'}, {out_dir / 'run.mcap'}")
    return metrics


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="make eval", description=__doc__)
    p.add_argument("run_dir", type=Path)
    p.add_argument("--episodes", type=int, default=None)
    p.add_argument("--split", default="test", choices=["val", "test"])
    a = p.parse_args(argv)
    if not a.run_dir.is_dir():
        print(f"make eval: {a.run_dir} is not a directory (fix: RUN=outputs/<exp>/<timestamp>)", file=sys.stderr)
        return 2
    try:
        evaluate_run(a.run_dir, a.episodes, a.split)
    except USER_ERRORS as e:
        fail("make eval", e)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
