"""End to end: every experiment smoke-runs; runs are reproducible, resumable, recorded, replayable."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import TINY, TINY_ALGO, compose_cfg, repository_experiments
from uwrl.cli.common import CONF_DIR
from uwrl.recording import RunReader


# The first training losses and the final evaluation of every experiment's smoke run, recorded
# before the structure was refactored (UWRL_RECORD_FIRST_NUMBERS=1 rewrites it): a refactor that
# changes what an experiment computes fails here.
FIRST_NUMBERS = Path(__file__).parent / "data" / "first_numbers.json"
_FIRST_KEYS = ("train/loss", "train/loss_objective", "train/loss_critic", "train/step_norm")


def first_numbers(run_dir: Path, metrics: dict) -> dict:
    history = json.loads((run_dir / "history.json").read_text()) if (run_dir / "history.json").exists() else []
    out = {k: [r[k] for r in history if k in r][:3] for k in _FIRST_KEYS}
    out = {k: v for k, v in out.items() if v}
    for k in ("eval/mean_return", "eval/success_rate", "test/abs_rel", "test/transmission_mae", "test/loss"):
        if isinstance(metrics.get(k), (int, float)):
            out[k] = metrics[k]
    return out


def check_first_numbers(exp: str, got: dict) -> None:
    if os.environ.get("UWRL_RECORD_FIRST_NUMBERS"):
        import fcntl
        import tempfile

        FIRST_NUMBERS.parent.mkdir(exist_ok=True)
        with open(Path(tempfile.gettempdir()) / "uwrl_first_numbers.lock", "w") as lock:   # xdist workers share one file
            fcntl.flock(lock, fcntl.LOCK_EX)
            table = json.loads(FIRST_NUMBERS.read_text()) if FIRST_NUMBERS.exists() else {}
            table[exp] = got
            FIRST_NUMBERS.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        return
    want = json.loads(FIRST_NUMBERS.read_text()).get(exp)
    assert want is not None, f"{exp}: no recorded first numbers (record them: UWRL_RECORD_FIRST_NUMBERS=1)"
    assert set(got) == set(want), (exp, sorted(got), sorted(want))
    for k, v in want.items():
        assert np.allclose(got[k], v, rtol=1e-5, atol=1e-7), (exp, k, got[k], v)


# Experiments that only change settings of the experiment they inherit (named beside them), whose
# smoke run stays in the fast suite and covers their code path: their own smoke runs are `slow`.
SETTINGS_VARIANTS = {
    "arm_dqn_plus_b": "arm_dqn_plus_a", "arm_dqn_plus_c": "arm_dqn_plus_b",
    "arm_dqn_b_potential": "arm_dqn_a_potential", "arm_dqn_c_potential": "arm_dqn_b_potential",
    "quad_waypoint_depth_only": "quad_waypoint", "quad_wpnet_depth": "quad_wpnet_rgbd",
    "quad_depth_indoor": "quad_depth", "quad_depth_planner_pred": "quad_depth_planner",
    "quad_waypoint_rgbd_fs": "quad_waypoint", "quad_wpnet_rgbd_fs": "quad_wpnet_rgbd",
    "d3qn_simdepth_progress": "d3qn_simdepth", "d3qn_simdepth_raycast_90min": "d3qn_simdepth",
    "obstacle_distill_depth_90min": "obstacle_distill_depth",
}


def test_settings_variants_inherit_the_experiment_named():
    """The list above cannot rot: each variant's defaults list starts with its parent, and the parent
    is a shipped experiment."""
    import yaml

    for exp, parent in SETTINGS_VARIANTS.items():
        defaults = yaml.safe_load((CONF_DIR / "exp" / f"{exp}.yaml").read_text())["defaults"]
        assert defaults[0] == parent and parent in repository_experiments(), (exp, defaults)


@pytest.mark.parametrize("exp", [pytest.param(e, marks=pytest.mark.slow) if e in SETTINGS_VARIANTS else e
                                 for e in repository_experiments()])
def test_every_experiment_smoke_runs(exp, train_tiny):
    final, run_dir = train_tiny(exp)
    metrics = json.loads((run_dir / "metrics.json").read_text())
    check_first_numbers(exp, first_numbers(run_dir, metrics))
    if compose_cfg([f"exp={exp}"]).trainer.name == "perception":   # a perception model: test-split metrics
        assert "test/abs_rel" in metrics or "test/transmission_mae" in metrics or "test/loss" in metrics
        for name in ("config.yaml", "run.mcap", "checkpoints/last.pt", "model.pt", "curves.png", "history.json"):
            assert (run_dir / name).exists(), name
        return
    assert 0.0 <= final["eval/success_rate"] <= 1.0
    assert {"eval/success_rate", "eval/mean_return"} <= set(metrics)
    algo = compose_cfg([f"exp={exp}"]).algo.name
    if algo == "dqn":                                       # value-based: max-Q is a curve
        assert "eval/mean_max_q" in metrics
    task = compose_cfg([f"exp={exp}"]).task.name
    if task == "underwater_waypoint":                       # the waypoint task reports distances
        assert {"eval/final_distance", "eval/path_length", "scenario/seed_test/final_distance"} <= set(metrics)
    elif task == "underwater_obstacle":                     # the obstacle field: progress and collisions
        assert {"eval/distance_made_good", "eval/collision_rate", "eval/control_hz"} <= set(metrics)
    assert metrics["task"]["max_steps"] > 0                      # settings travel with the figure
    learned = compose_cfg([f"exp={exp}"]).trainer.name != "evaluate"   # non-learned policies have no curves to draw
    for name in ("config.yaml", "run.mcap", "checkpoints/last.pt") + (("curves.png", "history.json") if learned else ()):
        assert (run_dir / name).exists(), name


def test_dqn_trains_with_bf16_and_channels_last(train_tiny):
    """The smoke runs train DQN in fp32 (faster on CPUs without bf16 units); the experiments' bf16 +
    channels-last path trains here once and its losses are finite."""
    _, run_dir = train_tiny("arm_dqn_a", extra=["algo.bf16=true", "algo.channels_last=true", "trainer.total_frames=128"])
    losses = [r["train/loss"] for r in json.loads((run_dir / "history.json").read_text()) if "train/loss" in r]
    assert losses and np.isfinite(losses).all()


def test_same_seed_same_losses_and_returns(train_tiny):
    _, a = train_tiny(extra=["seed=3"])
    _, b = train_tiny(extra=["seed=3"])
    _, c = train_tiny(extra=["seed=4"])
    ha, hb, hc = (json.loads((d / "history.json").read_text()) for d in (a, b, c))
    key = lambda h, k: [r[k] for r in h if k in r]  # noqa: E731
    assert key(ha, "train/loss") == key(hb, "train/loss") and key(ha, "train/loss")
    assert key(ha, "eval/mean_return") == key(hb, "eval/mean_return")
    assert key(ha, "train/loss") != key(hc, "train/loss")


def test_resume_continues_frames_curves_and_recording(train_tiny, tmp_path):
    _, run_dir = train_tiny(extra=["trainer.total_frames=192"])
    before = json.loads((run_dir / "history.json").read_text())
    n_before = sum(c for _, c in RunReader(run_dir / "run.mcap").topics().values())
    final, same = train_tiny(extra=["trainer.total_frames=384", f"resume={run_dir}"], run_dir=tmp_path / "hydra-new")
    after = json.loads((run_dir / "history.json").read_text())
    assert after[:len(before)] == before                          # the curve goes on, not restarts
    frames = [r["frames"] for r in after]
    assert frames == sorted(frames) and frames[-1] >= 384 and frames[len(before)] > before[-1]["frames"] - 1
    reader = RunReader(run_dir / "run.mcap")
    assert sum(c for _, c in reader.topics().values()) > n_before
    ids = [e["episode"] for e in reader.episodes()]
    assert len(ids) == len(set(ids))                              # resumed episodes get fresh ids
    assert not (tmp_path / "hydra-new").exists() or not any((tmp_path / "hydra-new").iterdir())


def test_recorded_episodes_read_back_as_arrays(train_tiny):
    _, run_dir = train_tiny()
    r = RunReader(run_dir / "run.mcap")
    meta = r.metadata()
    assert "yaml" in meta["config"] and meta["versions"]["torch"].startswith("2.")
    eps = r.episodes()
    evals = [e for e in eps if e["kind"] == "eval"]
    assert evals, eps
    ep = r.episode(evals[0]["episode"])
    t = len(ep["step"])
    assert ep["/arm/camera"].shape == (t + 1, 84, 84) and ep["/arm/camera"].dtype == np.uint8
    assert ep["/arm/left/joints"].shape == (t + 1, 4, 7)
    assert ep["q_values"].shape == (t, 9)
    assert np.isclose(ep["reward"].sum(), evals[0]["info"]["return"])
    scal = r.scalars()
    assert "eval/success_rate" in scal and "train/loss" in scal


def test_replay_rrd_of_a_run_verifies(train_tiny, tmp_path):
    import shutil

    from uwrl.recording.replay import write_episode_rrd

    _, run_dir = train_tiny()
    ep = RunReader(run_dir / "run.mcap").episodes()[0]
    counts = write_episode_rrd(run_dir / "run.mcap", ep["episode"], tmp_path / "replay.rrd")
    assert counts["/world/arm/camera"] == ep["n_steps"] + 1
    assert counts["/metrics/reward"] == ep["n_steps"]
    rerun = shutil.which("rerun") or os.path.join(os.path.dirname(sys.executable), "rerun")
    if os.path.exists(rerun):
        assert subprocess.run([rerun, "rrd", "verify", str(tmp_path / "replay.rrd")], capture_output=True).returncode == 0


def test_sigterm_checkpoints_closes_mcap_and_exits_in_one_line(tmp_path):
    over = [o for o in TINY if not o.startswith("trainer.total_frames")] + TINY_ALGO["dqn"] + [
        "trainer.total_frames=1000000", f"hydra.run.dir={tmp_path}/run"]
    p = subprocess.Popen([sys.executable, "-m", "uwrl.cli.train", "exp=arm_dqn_a", *over], cwd=CONF_DIR.parent,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not (tmp_path / "run" / "history.json").exists():
        time.sleep(0.5)
    time.sleep(2)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGTERM
    lines = [ln for ln in err.splitlines() if ln.startswith("uwrl:")]
    assert len(lines) == 1 and "SIGTERM" in lines[0] and "resume=" in lines[0]
    assert "Traceback" not in err
    assert (tmp_path / "run" / "checkpoints" / "last.pt").exists()
    RunReader(tmp_path / "run" / "run.mcap")                      # complete: opens without a warning


def test_sweep_summary_reports_failures(tmp_path):
    from uwrl.train.sweep import write_summary

    for i, (seed, status) in enumerate([(0, "ok"), (1, "ok"), (2, "failed")]):
        job = tmp_path / str(i)
        (job / ".hydra").mkdir(parents=True)
        (job / ".hydra" / "overrides.yaml").write_text(f"- exp=quickstart\n- seed={seed}\n")
        (job / "status.json").write_text(json.dumps({"status": status, "error": "boom"}))
        if status == "ok":
            (job / "metrics.json").write_text(json.dumps({"eval/success_rate": 0.5 + 0.1 * seed}))
    s = write_summary(tmp_path)
    row = s["configs"]["exp=quickstart"]
    assert row["n"] == 2 and np.isclose(row["eval/success_rate"]["mean"], 0.55)
    assert np.isclose(row["eval/success_rate"]["std"], np.std([0.5, 0.6], ddof=1))
    assert s["failed"][0]["job"] == "2" and "boom" in (tmp_path / "summary.md").read_text()
    assert (tmp_path / "summary.png").exists()


@pytest.mark.slow
def test_real_sweep_runs_jobs_in_parallel_and_survives_a_failing_job(tmp_path):
    over = [o for o in TINY if not o.startswith("threads")] + TINY_ALGO["dqn"]
    r = subprocess.run([sys.executable, "-m", "uwrl.cli.train", "--multirun", "exp=arm_dqn_a", "seed=0,1",
                        "algo.lr=1e-4,-1", *over, f"hydra.sweep.dir={tmp_path}/sweep"],
                       cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    s = json.loads((tmp_path / "sweep" / "summary.json").read_text())
    assert len(s["failed"]) == 2 and sum(c["n"] for c in s["configs"].values()) == 2


def test_make_eval_writes_metrics_table_and_replayable_recording(train_tiny):
    from uwrl.train.evaluate_run import evaluate_run

    _, run_dir = train_tiny()
    m = evaluate_run(run_dir, episodes=5)
    out = json.loads((run_dir / "eval" / "metrics.json").read_text())
    assert out["eval/episodes"] == 5 and out["eval/split"] == "test" and 0 <= m["eval/success_rate"] <= 1
    assert "| eval/success_rate |" in (run_dir / "eval" / "table.md").read_text()
    assert len(RunReader(run_dir / "eval" / "run.mcap").episodes()) == 5


def test_resume_from_a_directory_without_checkpoint_fails_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "uwrl.cli.train", "exp=arm_dqn_a", *TINY, *TINY_ALGO["dqn"], f"resume={tmp_path}",
                        f"hydra.run.dir={tmp_path}/new"], cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2                                  # at preflight, before Hydra makes a directory
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no checkpoint" in lines[0] and "fix" in lines[0]
    assert not (tmp_path / "new").exists()


# -- threads that fit the machine (uwrl.threads) ------------------------------------------------
from uwrl.threads import Load, choose_threads, measure_load  # noqa: E402


@pytest.mark.parametrize("load, expect", [
    (Load(cores=16, busy=0.1, peers=0), 16),        # idle: every core
    (Load(cores=2, busy=1.0, peers=0), 1),          # one other CPU-bound job on 2 cores (issue 18)
    (Load(cores=2, busy=2.0, peers=0), 1),          # all busy: still one
    (Load(cores=8, busy=2.6, peers=0), 5),          # 2.6 busy cores round to 3
    (Load(cores=16, busy=0.0, peers=3), 4),         # three uwrl jobs started together: a quarter each
    (Load(cores=16, busy=12.0, peers=1), 4),        # the busier limit wins
    (Load(cores=4, busy=-0.5, peers=0), 4),         # a measurement glitch never exceeds the cores
])
def test_auto_threads_fit_the_idle_cores_and_the_other_jobs(load, expect):
    n, why = choose_threads(0, load=load)
    assert n == expect
    assert why.startswith(f"{expect} torch thread") and f"{load.cores} cores" in why and "threads=N" in why
    assert ("other uwrl job" in why) == (load.peers > 0)


def test_explicit_threads_win_and_a_sweep_job_takes_one():
    busy = Load(cores=2, busy=2.0, peers=5)
    assert choose_threads(3, load=busy) == (3, "3 torch threads (threads=3 given)")
    assert choose_threads(0, multirun=True, load=busy)[0] == 1
    assert choose_threads(2, multirun=True, load=busy)[0] == 2


def test_jobs_registry_counts_live_jobs_and_drops_stale_ones(tmp_path):
    from uwrl.threads import _start_time, register_job

    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        time.sleep(0.2)
        (tmp_path / f"{live.pid}.pid").write_text(_start_time(live.pid) or "")
        dead = subprocess.Popen([sys.executable, "-c", "pass"])
        dead.wait()
        (tmp_path / f"{dead.pid}.pid").write_text("1")        # a job killed without cleaning up
        (tmp_path / f"{live.pid + 1}.pid").write_text("0")     # its pid reused: another start time
        mine = register_job(tmp_path)                          # this process never counts itself
        load = measure_load(window=0.05, jobs_dir=tmp_path)
        assert load.peers == 1 and mine.exists()
        assert not (tmp_path / f"{dead.pid}.pid").exists()
        assert 0.0 <= load.busy <= (os.cpu_count() or 1) + 1e-6 and load.cores >= 1
    finally:
        live.kill()
        live.wait()
    assert measure_load(window=0.05, jobs_dir=tmp_path).peers == 0


def test_training_prints_its_thread_choice_and_sets_torch(monkeypatch, capsys, train_tiny):
    import torch

    import uwrl.threads

    monkeypatch.setattr(uwrl.threads, "measure_load", lambda *a, **k: Load(cores=2, busy=1.0, peers=0))
    before = torch.get_num_threads()
    try:
        _, run_dir = train_tiny("quickstart", ["threads=0"])
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    out = capsys.readouterr().out
    assert "uwrl: 1 torch thread (2 cores, 1.0 busy; threads=N to set)" in out
    assert compose_cfg().threads == 0 and "threads: 1" in (run_dir / "config.yaml").read_text()


# -- failed set-up leaves nothing behind (uwrl.train.status) --------------------------------------
def _empty_mcap(path):
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("config", {"yaml": "x"})
        w.finish()


def _setup_leftovers(run_dir):
    """What set-up writes before any result (Hydra's record, config, empty recording and checkpoints)."""
    (run_dir / ".hydra").mkdir(parents=True)
    (run_dir / ".hydra" / "overrides.yaml").write_text("- exp=quickstart\n")
    (run_dir / "train.log").write_text("")
    (run_dir / "config.yaml").write_text("seed: 0\n")
    (run_dir / "checkpoints").mkdir()
    _empty_mcap(run_dir / "run.mcap")
    return run_dir


def test_a_run_without_results_is_removed_one_with_results_is_marked_failed(tmp_path):
    from uwrl.train.status import has_results, read_status, settle_failed_run

    empty = _setup_leftovers(tmp_path / "empty")
    assert not has_results(empty)
    assert settle_failed_run(empty, "boom") == "removed" and not empty.exists()

    kept = _setup_leftovers(tmp_path / "kept")
    (kept / "checkpoints" / "last.pt").write_bytes(b"x")
    assert settle_failed_run(kept, "boom at 4000 frames") == "marked"
    assert read_status(kept) == {"status": "failed", "error": "boom at 4000 frames"}
    assert (kept / "checkpoints" / "last.pt").exists() and (kept / "run.mcap").exists()

    for extra in ("history.json", "metrics.json", "model.pt", "eval"):   # any result, or an unknown file
        d = _setup_leftovers(tmp_path / extra.replace(".", "_"))
        (d / extra).write_text("{}")
        assert has_results(d), extra
    damaged = _setup_leftovers(tmp_path / "damaged")
    (damaged / "run.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\0" * 40)   # unreadable: kept, to be safe
    assert has_results(damaged)

    job = _setup_leftovers(tmp_path / "job")                 # a sweep job keeps its record for the summary
    assert settle_failed_run(job, "boom", keep_record=True) == "marked"
    assert sorted(p.name for p in job.iterdir()) == [".hydra", "status.json", "train.log"]
    assert settle_failed_run(tmp_path / "nothing", "boom") is None


def test_a_run_failing_in_set_up_leaves_no_directory(tmp_path):
    r = subprocess.run([sys.executable, "-m", "uwrl.cli.train", "exp=arm_dqn_a", *TINY, *TINY_ALGO["dqn"],
                        "algo.network=nosuch", f"hydra.run.dir={tmp_path}/run"], cwd=CONF_DIR.parent,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and "unknown network 'nosuch'" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "run").exists()


def test_a_run_failing_after_its_first_checkpoint_is_kept_and_marked_failed(train_tiny, tmp_path, monkeypatch):
    from uwrl.train.run import Run
    from uwrl.train.status import read_status

    save = Run.save

    def save_then_fail(self, *a, **k):
        save(self, *a, **k)
        raise FloatingPointError("loss became nan (fix: a smaller algo.lr)")

    monkeypatch.setattr(Run, "save", save_then_fail)
    with pytest.raises(FloatingPointError):
        train_tiny("quickstart", run_dir=tmp_path / "run")
    status = read_status(tmp_path / "run")
    assert status["status"] == "failed" and "loss became nan" in status["error"]
    assert (tmp_path / "run" / "checkpoints" / "last.pt").is_file()


def test_newest_run_lookups_skip_failed_runs(tmp_path):
    from uwrl.reports.depth_table import latest_runs
    from uwrl.reports.obstacle_table import latest_run
    from uwrl.perception.checkpoint import latest_checkpoint
    from uwrl.train.status import write_status

    for exp in ("geonet_depth", "d3qn_simdepth"):
        for stamp, status in (("2026-01-01_00-00-00", "ok"), ("2026-01-02_00-00-00", "failed"),
                              ("2026-01-03_00-00-00", None)):          # the newest: still running
            d = tmp_path / exp / stamp
            d.mkdir(parents=True)
            (d / "model.pt").write_bytes(b"x")
            if status:
                (d / "metrics.json").write_text("{}")
                write_status(d, status, "boom" if status == "failed" else None)
    (tmp_path / "d3qn_simdepth" / "2026-01-02_00-00-00" / "eval").mkdir()
    (tmp_path / "d3qn_simdepth" / "2026-01-02_00-00-00" / "eval" / "metrics.json").write_text("{}")
    oldest = "2026-01-01_00-00-00"
    assert latest_checkpoint("geonet", tmp_path) == tmp_path / "geonet_depth" / oldest / "model.pt"
    assert latest_runs(tmp_path, ("geonet_depth",)) == [tmp_path / "geonet_depth" / oldest]
    assert latest_run(tmp_path, "d3qn_simdepth") == tmp_path / "d3qn_simdepth" / oldest
    assert latest_run(tmp_path, "d3qn_simdepth", "eval") is None     # only the failed run has that evaluation
