"""Evaluation of a finished run's last checkpoint (``make eval``): the policy without exploration
on the test seeds and the experiment's scenarios, optionally with another perception model in its
observation path or with config changes, into ``<run dir>/eval[_<perception>][_<changes>]/``."""
from __future__ import annotations

from pathlib import Path

from uwrl.jsonio import dump_json
from uwrl.train.evaluate import eval_dir_name


def with_perception(cfg, name: str, checkpoint: str, out_key: str | None):
    """``cfg`` with ``perception=<name>`` composed from conf/perception/ and its checkpoint set."""
    from omegaconf import OmegaConf, open_dict

    from uwrl.paths import known_options
    from uwrl.config import compose_config

    from uwrl.train.runner import resolve_latest

    if name not in known_options("perception"):
        raise ValueError(f"unknown perception '{name}'; known: {', '.join(known_options('perception'))}")
    if checkpoint == "latest":
        checkpoint = resolve_latest(name)
    p = compose_config([f"perception={name}", f"perception.checkpoint={checkpoint}"]
                       + ([f"perception.observe.out_key={out_key}"] if out_key else [])).perception
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.perception = OmegaConf.to_container(p, resolve=True)
    return cfg


def with_changes(cfg, changes: list[str]):
    """``cfg`` with each ``key=value`` (YAML value) set; the config's own schemas check them when built."""
    import yaml
    from omegaconf import OmegaConf

    cfg = cfg.copy()
    for c in changes:
        key, sep, value = c.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {c!r}: expected KEY=VALUE (fix: --set sim.scene.texture=true)")
        OmegaConf.update(cfg, key.strip(), yaml.safe_load(value) if value else None, force_add=True)
    return cfg




def write_results(out_dir: Path, metrics: dict, settings: dict, changes: list[str]) -> None:
    """``metrics.json`` (with the settings as ``task``) and ``table.md`` of one evaluation."""
    from uwrl.train.run import undefined_reasons

    if changes:
        metrics["eval/changes"] = " ".join(changes)
    out = {**metrics, "task": settings}
    dump_json(out_dir / "metrics.json", out, indent=2, reasons=undefined_reasons(out))
    lines = ["| metric | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in metrics.items()]
    lines.append("\ntask: " + ", ".join(f"{k}={v}" for k, v in settings.items()))
    (out_dir / "table.md").write_text("\n".join(lines) + "\n")


def with_threads(cfg, threads: int):
    """``cfg`` with the torch thread count of this evaluation (``threads`` 0: uwrl.threads' choice for
    today's load, not the count the training ran with), set for torch too."""
    from omegaconf import open_dict

    from uwrl.threads import job_threads

    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.threads = job_threads(threads, who="make eval")
    return cfg


def evaluate_run(run_dir: Path, episodes: int | None = None, split: str = "test", perception: str | None = None,
                 checkpoint: str = "latest", changes: list[str] | None = None, threads: int = 0) -> dict:
    from omegaconf import OmegaConf

    from uwrl.build import make_algo, make_env
    from uwrl.train.loop import evaluate_final
    from uwrl.train.run import Run, print_table

    cfg_path = run_dir / "config.yaml"
    if not cfg_path.is_file():
        raise FileNotFoundError(f"{cfg_path} missing (fix: RUN must be a run directory made by make train)")
    cfg = OmegaConf.load(cfg_path)
    changes = list(changes or [])
    if cfg.trainer.name == "perception":
        cfg = with_threads(with_changes(cfg, changes + [f"trainer.split={split}"]), threads)
        return _evaluate_perception(cfg, run_dir, perception, changes + ([f"split={split}"] if split != "test" else []))
    if perception:
        cfg = with_perception(cfg, perception, checkpoint, cfg.algo.get("obs_key"))
    if changes:                      # after the perception swap, so perception.* can be changed too
        cfg = with_changes(cfg, changes)
    cfg = with_threads(cfg, threads)
    state = Run.load(run_dir)
    n = episodes or cfg.trainer.final_eval_episodes
    env = make_env(cfg, 1, seed=cfg.seed)
    algo = make_algo(cfg, env)
    algo.load_state_dict(state["algo"])
    out_dir = run_dir / eval_dir_name(perception, changes)
    out_dir.mkdir(exist_ok=True)
    rec = Run(out_dir, cfg)
    metrics = evaluate_final(cfg, rec, algo.act_greedy, int(state["frames"]), n, split)
    rec.close()
    settings = env.core.describe()
    metrics.update({"eval/split": split, "eval/episodes": n, "checkpoint_frames": int(state["frames"])})
    if perception:
        from uwrl.perception.checkpoint import provenance

        metrics.update(provenance(perception, cfg.perception.checkpoint))
    write_results(out_dir, metrics, settings, changes)
    print_table(f"{cfg.exp_name}: {n} {split} episodes without exploration of {run_dir}", metrics, settings)
    print(f"written: {out_dir / 'metrics.json'}, {out_dir / 'table.md'}, {out_dir / 'run.mcap'}")
    return metrics


def _evaluate_perception(cfg, run_dir: Path, perception: str | None, changes: list[str]) -> dict:
    """A perception run: its model.pt scored on the test split again, into ``<run dir>/eval/``
    (``eval_split-val/`` for the validation split: the depth table reads ``eval/`` as the newer test figures)."""
    from uwrl.train.perception import evaluate_perception_run
    from uwrl.train.run import print_table

    if perception:
        raise ValueError(f"{run_dir} is a perception run; --perception swaps the model of a closed-loop run "
                         f"(fix: drop --perception, or RUN=<a d3qn run>)")
    out_dir = run_dir / eval_dir_name(None, changes)
    out_dir.mkdir(exist_ok=True)
    metrics, settings = evaluate_perception_run(cfg, run_dir)
    write_results(out_dir, metrics, settings, changes)
    print_table(f"{cfg.exp_name}: {run_dir / 'model.pt'} on the {cfg.trainer.split} split of {cfg.dataset.name}", metrics, settings)
    print(f"written: {out_dir / 'metrics.json'}, {out_dir / 'table.md'}")
    return metrics
