"""``make tune``: a hyperparameter search with Optuna's TPE sampler, its trials run as Ray tasks.

Optuna is used directly with a storage shared by the driver and the trials (a journal file in
the search dir, or ``storage:`` an RDB URL for a cluster without a shared disk), not through
Ray Tune's OptunaSearch: the storage is the search's whole state, so a search that crashed or
was stopped resumes by reopening it (finished and pruned trials stay done, an interrupted one
continues from its checkpoint), the pruner reads every trial's validation curve from there,
and each trial stays an ordinary uwrl run directory (``python -m uwrl.cli.train``) rather than a
Tune trial folder. Ray places the trials (``trial.num_cpus``/``num_gpus``) on a local head or
an existing cluster and reruns a trial whose worker died.

Each trial trains on ``train_seed`` and is scored on its validation curve (history.json, the
periodic evaluation on validation seeds): the last value of ``metric``. The pruner sees every
validation point and stops poor trials (SIGINT: the run checkpoints and exits). The test
seeds are used once, by the best configuration retrained on ``rerun_seeds``.

Layout of a search dir: search.yaml (the settings), study.journal (Optuna), trials/<n>/ (run
dirs), logs/trial-<n>.log, search.md / trials.json / curves.png / importances.json,
best.yaml (an experiment overlay, also installed as conf/exp/<exp>_tuned.yaml), best/seed<s>/."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from uwrl.tune.report import validation_curve
from uwrl.tune.space import as_override, distributions, make_pruner

TRAIN = [sys.executable, "-m", "uwrl.cli.train"]
STUDY = "search"


# -- the trials' side ---------------------------------------------------------------------------
def _die_with_parent() -> None:
    """The trial process gets SIGTERM (it checkpoints) when the Ray worker running it dies."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def open_storage(url: str):
    import optuna

    if url.startswith("journal:"):
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        return JournalStorage(JournalFileBackend(url[len("journal:"):]))
    return optuna.storages.get_storage(url)


def run_trial(job: dict) -> dict:
    """One trial: the train command, resumed from its checkpoint on a rerun, its validation
    points reported to the study as they appear; ``state`` complete | pruned | failed."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    run_dir, log_path = Path(job["run_dir"]), Path(job["log"])
    log_path.parent.mkdir(parents=True, exist_ok=True)
    trial = None
    if job.get("trial_id") is not None:
        storage = open_storage(job["storage"])
        study = optuna.load_study(study_name=STUDY, storage=storage, pruner=make_pruner(OmegaConf.create(job["pruner"])))
        trial = optuna.trial.Trial(study, job["trial_id"])
        reported = set(storage.get_trial(job["trial_id"]).intermediate_values)
    t0 = time.time()
    error = None
    for attempt in range(job["retries"] + 1):
        argv = list(job["argv"])
        if (run_dir / "checkpoints" / "last.pt").is_file() and (run_dir / "config.yaml").is_file():
            argv.append(f"resume={run_dir}")
        elif run_dir.exists():
            import shutil

            shutil.rmtree(run_dir)        # an attempt that left nothing to resume starts afresh
        pruned = False
        with open(log_path, "a") as log:
            log.write(f"\n== attempt {attempt + 1}: {' '.join(argv)}\n")
            log.flush()
            proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=job["cwd"],
                                    env={**os.environ, "OMP_NUM_THREADS": str(job["threads"])},
                                    preexec_fn=_die_with_parent)
            try:
                while True:
                    try:
                        proc.wait(timeout=job["poll_s"])
                        break
                    except subprocess.TimeoutExpired:
                        pass
                    if trial is None or pruned:
                        continue
                    for frames, value in validation_curve(run_dir, job["metric"]):
                        if frames in reported:
                            continue
                        trial.report(value, frames)
                        reported.add(frames)
                        if trial.should_prune():
                            pruned = True
                            proc.send_signal(signal.SIGINT)   # the run checkpoints and exits
                            break
                proc.wait()
            except BaseException:                # cancelled (the search stops): the run checkpoints
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=300)
                except subprocess.TimeoutExpired:
                    proc.kill()
                raise
        curve = validation_curve(run_dir, job["metric"])
        result = {"frames": curve[-1][0] if curve else 0, "value": curve[-1][1] if curve else None,
                  "attempts": attempt + 1, "wall_s": round(time.time() - t0, 1)}
        if pruned:
            return {**result, "state": "pruned"}
        if proc.returncode == 0 and (run_dir / "metrics.json").is_file():
            if result["value"] is None:
                return {**result, "state": "failed",
                        "error": f"no validation value of {job['metric']} in history.json "
                                 f"(fix: metric: a key the periodic validation logs, e.g. eval/success_rate)"}
            return {**result, "state": "complete"}
        error = _last_line(log_path) or f"exit code {proc.returncode}"
    return {**result, "state": "failed", "error": error}


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1][:300] if lines else ""


# -- the driver ---------------------------------------------------------------------------------
class Search:
    def __init__(self, spec: DictConfig, search_dir: Path, train_command: list[str] | None = None,
                 exp_dir: Path | None = None):
        from uwrl.paths import CONF_DIR

        self.spec = spec
        self.dir = Path(search_dir).resolve()
        self.train = list(train_command or TRAIN)
        self.exp_dir = Path(exp_dir) if exp_dir is not None else CONF_DIR / "exp"
        self.storage_url = spec.storage or f"journal:{self.dir / 'study.journal'}"
        self.distributions = distributions(spec)

    def study(self):
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = optuna.samplers.TPESampler(seed=self.spec.sampler_seed, n_startup_trials=self.spec.n_startup_trials,
                                             constant_liar=self.spec.max_concurrent > 1)
        return optuna.create_study(study_name=STUDY, storage=open_storage(self.storage_url), sampler=sampler,
                                   pruner=make_pruner(self.spec.pruner), direction=self.spec.direction,
                                   load_if_exists=True)

    def trial_dir(self, number: int) -> Path:
        return self.dir / "trials" / f"{number:03d}"

    def argv(self, params: dict, run_dir: Path, seed: int) -> list[str]:
        s = self.spec
        return [*self.train, f"exp={s.exp}", *[str(o) for o in s.overrides],
                *[as_override(k, v) for k, v in params.items()], f"seed={seed}",
                f"hydra.run.dir={run_dir}", "logger.progress=false", f"threads={s.trial.threads}"]

    def job(self, params: dict, run_dir: Path, log: Path, seed: int, trial_id: int | None) -> dict:
        s = self.spec
        return {"argv": self.argv(params, run_dir, seed), "run_dir": str(run_dir), "log": str(log),
                "cwd": os.getcwd(), "threads": s.trial.threads, "retries": s.trial.retries, "poll_s": s.trial.poll_s,
                "metric": s.metric, "storage": self.storage_url, "trial_id": trial_id,
                "pruner": OmegaConf.to_container(s.pruner)}

    def run(self) -> dict:
        """Every missing trial, then the report and the best configuration on the test seeds."""
        import optuna
        import ray

        from uwrl.tune.cluster import ray_cluster
        from uwrl.tune.report import write_report

        self.dir.mkdir(parents=True, exist_ok=True)
        (self.dir / "search.yaml").write_text(OmegaConf.to_yaml(self.spec))
        study = self.study()
        TS = optuna.trial.TrialState
        interrupted = study.get_trials(deepcopy=False, states=(TS.RUNNING,))
        done = len(study.get_trials(deepcopy=False, states=(TS.COMPLETE, TS.PRUNED, TS.FAIL)))
        to_start = max(0, self.spec.n_trials - done - len(interrupted))
        if interrupted:
            print(f"uwrl tune: continuing {len(interrupted)} interrupted trial(s) "
                  f"({', '.join(str(t.number) for t in interrupted)}); {done} done", file=sys.stderr)
        t0 = time.time()
        with ray_cluster(self.spec.ray.address, self.spec.ray.num_cpus, self.spec.ray.num_gpus):
            remote = ray.remote(run_trial).options(num_cpus=self.spec.trial.num_cpus,
                                                   num_gpus=self.spec.trial.num_gpus,
                                                   max_retries=self.spec.trial.retries, retry_exceptions=False)
            running: dict = {}
            try:
                while interrupted or to_start > 0 or running:
                    budget = self.spec.time_budget_min
                    if budget is not None and time.time() - t0 > 60 * budget and (interrupted or to_start > 0):
                        print(f"uwrl tune: time budget of {budget:g} min spent; {to_start} trial(s) not started",
                              file=sys.stderr)
                        interrupted, to_start = [], 0
                        if not running:
                            break
                    while len(running) < self.spec.max_concurrent and (interrupted or to_start > 0):
                        if interrupted:
                            t = interrupted.pop(0)
                            number, trial_id, params = t.number, t._trial_id, t.params
                        else:
                            t = study.ask(self.distributions)
                            number, trial_id, params = t.number, t._trial_id, t.params
                            to_start -= 1
                        d = self.trial_dir(number)
                        job = self.job(params, d, self.dir / "logs" / f"trial-{number:03d}.log",
                                       self.spec.train_seed, trial_id)
                        print(f"uwrl tune: trial {number} {' '.join(as_override(k, v) for k, v in params.items())}",
                              file=sys.stderr)
                        running[remote.remote(job)] = number
                    ready, _ = ray.wait(list(running), num_returns=1)
                    number = running.pop(ready[0])
                    self.settle(study, number, ready[0])
            except KeyboardInterrupt:
                for ref in running:
                    ray.cancel(ref)
                ray.wait(list(running), num_returns=len(running), timeout=300)
                raise
            summary = write_report(self, study, wall_s=time.time() - t0)
            summary["rerun"] = self.rerun_best(remote, summary)
        from uwrl.tune.report import write_best

        write_best(self, summary)
        return summary

    def settle(self, study, number: int, ref) -> None:
        """The trial's outcome into the study (and a worker lost on every try as a failure)."""
        import optuna
        import ray

        TS = optuna.trial.TrialState
        try:
            r = ray.get(ref)
        except ray.exceptions.RayError as e:
            r = {"state": "failed", "error": f"{type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''}"}
        trial_id = study.trials[number]._trial_id
        storage = open_storage(self.storage_url)
        for k in ("attempts", "wall_s", "error", "frames"):
            if r.get(k) is not None:
                storage.set_trial_user_attr(trial_id, k, r[k])
        if r["state"] == "complete":
            study.tell(number, r["value"])
        elif r["state"] == "pruned":
            study.tell(number, state=TS.PRUNED)
        else:
            study.tell(number, state=TS.FAIL)
        value = "" if r.get("value") is None else f" {self.spec.metric}={r['value']:.4g}"
        print(f"uwrl tune: trial {number} {r['state']}{value}{' (' + r['error'] + ')' if r.get('error') else ''}",
              file=sys.stderr)

    def rerun_best(self, remote, summary: dict) -> list[dict]:
        """The best configuration retrained on each of ``rerun_seeds``; their final (test-seed)
        metrics. Finished reruns are kept on a resume."""
        import ray

        best = summary.get("best")
        if best is None:
            return []
        refs, out = {}, []
        for seed in self.spec.rerun_seeds:
            d = self.dir / "best" / f"seed{seed}"
            if not (d / "metrics.json").is_file():
                refs[seed] = remote.remote(self.job(best["params"], d, self.dir / "logs" / f"best-seed{seed}.log",
                                                    int(seed), None))
        for seed in self.spec.rerun_seeds:
            d = self.dir / "best" / f"seed{seed}"
            if seed in refs:
                try:
                    ray.get(refs[seed])
                except ray.exceptions.RayError:
                    pass
            metrics = json.loads((d / "metrics.json").read_text()) if (d / "metrics.json").is_file() else None
            out.append({"seed": int(seed), "run_dir": str(d), "metrics": metrics})
        return out
