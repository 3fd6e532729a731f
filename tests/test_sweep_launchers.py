"""make sweep launchers: the local Ray head binds to 127.0.0.1 only; launcher=ray and
submitit_local (the stand-in for Slurm) give the joblib launcher's metrics on the same seeds;
a failing job is reported without blocking the others; a Ray job whose worker is SIGKILLed is
rerun and the sweep completes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import TINY, TINY_ALGO, TINY_EVALUATE

LOOPBACK = {"127.0.0.1", "::ffff:127.0.0.1", "::1"}


def test_local_ray_head_listens_on_loopback_only():
    """Every socket a process of the local head listens on (GCS, raylet, workers, agents) is
    bound to the loopback address, while a task runs."""
    import psutil
    import ray

    from uwrl.tune.cluster import ray_cluster

    with ray_cluster(num_cpus=1):
        assert ray.get(ray.remote(lambda: os.getpid()).remote()) != os.getpid()
        ours = {p.pid for p in psutil.Process().children(recursive=True)} | {os.getpid()}
        listening = [(c.laddr.ip, c.laddr.port, c.pid) for c in psutil.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN and c.pid in ours]
    assert len(listening) >= 3, listening          # GCS, raylet, a worker at least: the check sees them
    outside = [x for x in listening if x[0] not in LOOPBACK]
    assert not outside, f"listening beyond 127.0.0.1: {outside}"


def sweep(tmp_path: Path, name: str, *args: str, timeout: float = 400, env: dict | None = None
          ) -> tuple[Path, subprocess.CompletedProcess]:
    d = tmp_path / name
    proc = subprocess.run([sys.executable, "-m", "uwrl.cli.train", "--multirun", *args, f"hydra.sweep.dir={d}"],
                          capture_output=True, text=True, timeout=timeout, env=env or {**os.environ, "OMP_NUM_THREADS": "1"})
    return d, proc


def job_metrics(sweep_dir: Path) -> dict[str, dict]:
    """Per seed, the final metrics that do not depend on the machine's speed."""
    out = {}
    for job in sorted(p for p in sweep_dir.iterdir() if (p / "metrics.json").is_file()):
        seed = next(o for o in (job / ".hydra" / "overrides.yaml").read_text().split() if o.startswith("seed="))
        m = json.loads((job / "metrics.json").read_text())
        out[seed] = {k: v for k, v in m.items() if "hz" not in k and "fps" not in k and k != "wall_s"}
    return out


@pytest.mark.slow
def test_ray_and_submitit_local_sweeps_match_joblib(tmp_path):
    """The same 2 evaluation jobs (seeds 0, 1) through joblib, Ray and submitit_local: equal
    final metrics per seed and the same summary table."""
    args = ["exp=arm_random", "seed=0,1", *TINY_EVALUATE]
    results = {}
    for launcher in ("joblib", "ray", "submitit_local"):
        d, proc = sweep(tmp_path, launcher, *args, f"launcher={launcher}")
        assert proc.returncode == 0, proc.stderr[-3000:]
        results[launcher] = (job_metrics(d), json.loads((d / "summary.json").read_text()))
    base_jobs, base_summary = results["joblib"]
    assert set(base_jobs) == {"seed=0", "seed=1"} and base_jobs["seed=0"] != base_jobs["seed=1"]
    for launcher in ("ray", "submitit_local"):
        jobs, summary = results[launcher]
        assert jobs == base_jobs, launcher
        assert list(summary["configs"]) == list(base_summary["configs"]), launcher
        for key, row in summary["configs"].items():
            assert row["eval/success_rate"] == base_summary["configs"][key]["eval/success_rate"]


@pytest.mark.slow
def test_ray_sweep_reports_a_failing_job_and_finishes_the_others(tmp_path):
    """seed=1000000 is outside the train range: that job fails on each of its 2 attempts and is
    listed failed in the summary; seeds 0 and 1 finish."""
    d, proc = sweep(tmp_path, "ray", "exp=arm_random", "seed=0,1,1000000", *TINY_EVALUATE, "launcher=ray")
    assert proc.returncode == 0, proc.stderr[-3000:]
    s = json.loads((d / "summary.json").read_text())
    (row,) = s["configs"].values()
    assert row["n"] == 2 and sorted(row["seeds"]) == ["0", "1"]
    assert [f["job"] for f in s["failed"]] == ["2"] and "train range" in s["failed"][0]["error"]
    assert "job 2 failed after 2 attempts" in proc.stdout + proc.stderr   # retried once


@pytest.mark.slow
def test_ray_job_killed_with_sigkill_is_rerun(tmp_path):
    """SIGKILL of the Ray worker running job 0 once it has a checkpoint: Ray reruns the task, the
    job resumes from its checkpoint and both jobs end ok in the summary."""
    import psutil

    d = tmp_path / "ray"
    frames = ["trainer.total_frames=6144", "trainer.checkpoint_every_frames=256"]   # a window to kill it in after its first checkpoint
    proc = subprocess.Popen([sys.executable, "-m", "uwrl.cli.train", "--multirun", "exp=arm_dqn_a", "seed=0,1",
                             *TINY, *TINY_ALGO["dqn"], *frames, "launcher=ray", f"hydra.sweep.dir={d}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "OMP_NUM_THREADS": "1"})
    killed = None
    deadline = time.time() + 300
    while killed is None and time.time() < deadline and proc.poll() is None:
        time.sleep(0.5)
        if not (d / "0" / "checkpoints" / "last.pt").is_file():
            continue
        for p in psutil.Process(proc.pid).children(recursive=True):
            try:
                if p.name().startswith("ray::execute_job") and any(
                        f.path.startswith(str(d / "0")) for f in p.open_files()):
                    p.send_signal(signal.SIGKILL)
                    killed = p.pid
                    break
            except psutil.Error:
                continue
    out, _ = proc.communicate(timeout=400)
    assert killed is not None, "no Ray worker of job 0 found to kill:\n" + out[-2000:]
    assert proc.returncode == 0, out[-3000:]
    s = json.loads((d / "summary.json").read_text())
    assert not s["failed"] and list(s["configs"].values())[0]["n"] == 2, s
    assert "resume=" in (d / "0" / ".hydra" / "overrides.yaml").read_text()   # the rerun continued the checkpoint
    assert json.loads((d / "0" / "metrics.json").read_text())["frames"] == 6144


@pytest.mark.parametrize("launcher, target", [("joblib", "JoblibLauncher"), ("ray", "uwrl_ray_launcher.ray_launcher.RayLauncher"),
                                              ("submitit_local", "LocalLauncher")])
def test_launcher_group_selects_the_hydra_launcher(launcher, target):
    """launcher=<name> picks Hydra's launcher (our plugin found in the hydra_plugins namespace)."""
    from hydra import compose, initialize_config_dir

    import uwrl.config  # noqa: F401  (registers the schemas)
    from uwrl.cli.common import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[f"launcher={launcher}"], return_hydra_config=True)
    assert cfg.hydra.launcher._target_.endswith(target)
    if launcher == "ray":
        assert cfg.hydra.launcher.ray.address is None and cfg.hydra.launcher.job.retries == 1


@pytest.mark.slow
def test_ray_sweep_attaches_to_an_existing_cluster_and_leaves_it_running(tmp_path):
    """``hydra.launcher.ray.address=host:port`` runs the jobs on a cluster started beforehand
    (`ray start --head`, 1 CPU, loopback only) instead of a local head, and the cluster is still
    up after the sweep (it is not ours to stop)."""
    import shutil
    import socket
    import tempfile

    temp = Path(tempfile.mkdtemp(prefix="uwrl-ray-"))   # short: Ray's unix sockets live under it (108-byte limit)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_bin = Path(sys.executable).with_name("ray")
    # token authentication off: the cluster and its clients share no token file here
    env = {**os.environ, "OMP_NUM_THREADS": "1", "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "disabled"}
    head = subprocess.Popen([str(ray_bin), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
                             "--num-cpus=1", "--include-dashboard=false", "--disable-usage-stats",
                             f"--temp-dir={temp}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    address = f"127.0.0.1:{port}"
    try:
        for _ in range(120):                       # the head's GCS port opens within seconds
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.5)
        status = subprocess.run([str(ray_bin), "status", f"--address={address}"], capture_output=True, text=True,
                                env=env, timeout=120)
        assert status.returncode == 0, status.stderr[-2000:]
        logs = temp / "session_latest" / "logs"
        drivers = lambda: set(logs.glob("python-core-driver-*"))   # noqa: E731  one per driver that connected
        before = drivers()
        d, proc = sweep(tmp_path, "attached", "exp=arm_random", "seed=0,1", *TINY_EVALUATE, "launcher=ray",
                        f"hydra.launcher.ray.address={address}", timeout=300, env=env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert set(job_metrics(d)) == {"seed=0", "seed=1"}
        assert drivers() - before                  # the sweep's driver connected to this cluster
        assert head.poll() is None                 # and the cluster outlived the sweep
        after = subprocess.run([str(ray_bin), "status", f"--address={address}"], capture_output=True, text=True,
                               env=env, timeout=60)
        assert after.returncode == 0 and "/1.0 CPU" in after.stdout, after.stdout
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp, ignore_errors=True)
