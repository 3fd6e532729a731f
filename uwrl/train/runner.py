"""Running one experiment into its run directory: the resume merge, validation of every sweep
job, the thread policy and the trainer its algorithm declares. ``make train`` (uwrl.cli.train) is
argument parsing around this; tests and the bench call it directly."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from omegaconf import DictConfig, open_dict

from uwrl.paths import CONF_DIR


# what a resumed run may change; everything else comes from the run's own config.yaml
RESUMABLE = ("trainer.total_frames", "trainer.total_steps", "trainer.epochs", "threads", "logger.progress", "resume")


def resume_config(cfg: DictConfig, overrides: list[str]) -> DictConfig:
    """The run's saved config, with only the RESUMABLE keys taken from this command."""
    from omegaconf import OmegaConf

    saved_path = Path(cfg.resume) / "config.yaml"
    if not saved_path.is_file() or not (Path(cfg.resume) / "checkpoints" / "last.pt").is_file():
        raise FileNotFoundError(f"no checkpoint at {Path(cfg.resume) / 'checkpoints' / 'last.pt'} "
                                f"(fix: pass a run directory that has config.yaml and checkpoints/last.pt)")
    saved = OmegaConf.load(saved_path)
    keys = [o.split("=", 1)[0].lstrip("+~") for o in overrides]
    other = [k for k in keys if k not in RESUMABLE and not k.startswith("hydra") and (CONF_DIR / k).is_dir() is False
             and OmegaConf.select(cfg, k) != OmegaConf.select(saved, k)]
    if other:
        raise ValueError(f"resume continues the run's own config; {', '.join(other)} cannot change "
                         f"(fix: pass only {', '.join(RESUMABLE)}, or start a new run)")
    given = {o.split("=", 1)[0] for o in overrides}
    with open_dict(saved):
        for key in RESUMABLE:
            if key in given:
                OmegaConf.update(saved, key, OmegaConf.select(cfg, key))
        if "threads" not in given:
            saved.threads = 0        # the saved count fitted the load then; auto fits today's
        saved.resume = str(cfg.resume)
    return saved


def resolve_latest(name: str, text: str = "latest") -> str:
    """``perception.checkpoint=latest`` (or ``latest:<exp>``) → the newest finished training run's
    model.pt (or the one-line error)."""
    from uwrl.perception.checkpoint import load_checkpoint

    return load_checkpoint(text, name)["path"]


def claim_run_dir(run_dir: Path) -> Path:
    """The directory this run owns. Hydra names it by the second the run started, so two runs of one
    experiment started in the same second get the same one: the first to claim it keeps it, a later
    one moves to ``<dir>-2``, ``-3``, ... and says so, and neither overwrites the other's recording."""
    import sys

    from uwrl.train.status import CLAIM_FILE

    run_dir, k = Path(run_dir), 1
    d = run_dir
    while True:
        d.mkdir(parents=True, exist_ok=True)
        try:
            (d / CLAIM_FILE).open("x").close()
            break
        except FileExistsError:
            k += 1
            d = run_dir.with_name(f"{run_dir.name}-{k}")
    if d != run_dir:
        print(f"uwrl: {run_dir} belongs to a run started in the same second; this run writes to {d}", file=sys.stderr)
    return d


def run_experiment(cfg: DictConfig, run_dir: Path, multirun: bool, overrides: list[str] | None = None) -> dict:
    """Train (or evaluate) ``cfg`` into ``run_dir``. On an error, a run directory without results
    is removed and one with results is marked failed (uwrl.train.status); a resumed run's own
    directory is left as the resume found it."""
    from uwrl.cli.common import one_line          # the same one-line condensing the CLI prints
    from uwrl.train.status import has_results, settle_failed_run

    if not cfg.get("resume"):
        run_dir = claim_run_dir(run_dir)
    try:
        return _run_experiment(cfg, run_dir, multirun, overrides)
    except BaseException as e:
        here = Path(run_dir)
        if cfg.get("resume") and Path(cfg.resume).resolve() == here.resolve():
            raise                      # a resumed run's own directory stays as the resume found it
        if not isinstance(e, SystemExit):
            settle_failed_run(here, one_line(e), keep_record=multirun)
        elif e.code not in (0, None) and not multirun and here.is_dir() and not has_results(here):
            shutil.rmtree(here, ignore_errors=True)   # interrupted in set-up: nothing to resume
        raise


def _run_experiment(cfg: DictConfig, run_dir: Path, multirun: bool, overrides: list[str] | None = None) -> dict:
    import uwrl.config as config
    from uwrl.registry import TRAINERS
    from uwrl.threads import job_threads
    from uwrl.train.run import Run, seed_everything
    from uwrl.train.status import write_status

    state = None
    if cfg.resume:
        cfg = resume_config(cfg, overrides or [])
        state = Run.load(Path(cfg.resume))
        if run_dir.resolve() != Path(cfg.resume).resolve() and run_dir.is_dir() and \
                set(os.listdir(run_dir)) <= {".hydra", "train.log", "status.json"}:
            shutil.rmtree(run_dir)   # Hydra's fresh dir is not needed: the run continues where it was
        run_dir = Path(cfg.resume)
    config.validate(cfg)             # every sweep job, not only the first combination
    with open_dict(cfg):
        cfg.threads = job_threads(cfg.threads, multirun)   # the run's config.yaml keeps the count it ran with
        if cfg.trainer.name != "perception" and str(cfg.perception.get("checkpoint")).startswith("latest"):
            cfg.perception.checkpoint = resolve_latest(cfg.perception.name, cfg.perception.checkpoint)   # the run's config names the file
        if str(cfg.algo.get("checkpoint")).startswith("latest"):          # a policy's trained network, named likewise
            from uwrl.perception.checkpoint import CheckpointError

            failed = None
            try:
                cfg.algo.checkpoint = resolve_latest(cfg.algo.name, cfg.algo.checkpoint)
            except CheckpointError as e:
                failed = str(e).replace("perception.checkpoint", "algo.checkpoint")
            if failed:
                raise CheckpointError(failed)
    seed_everything(cfg.seed)
    train = TRAINERS.get(cfg.trainer.name)      # the algorithm's (config.validate checked they agree)
    with Run(run_dir, cfg, resume=state is not None) as run:
        final = train(cfg, run, state)
    write_status(run_dir, "ok")
    return final
