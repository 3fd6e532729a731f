"""trainer.collector: multiprocess and Ray workers give [envs, T] batches that continue in time,
a run with 2 workers trains end to end, a SIGKILLed worker is replaced and collection goes on,
and bad settings fail with the fix named. collector=local's numbers are the golden
tests/data/first_numbers.json (tests/test_train.py)."""
import json
import os
import signal

import numpy as np
import pytest

from conftest import TINY, TINY_ALGO, assert_clean_failure, compose_cfg, run_cli

EXP = "arm_dqn_a_state"          # a state observation: the cheapest env with episodes, seeds and a replay buffer


def tiny_cfg(kind: str, workers: int = 2, extra=()):
    return compose_cfg([f"exp={EXP}", *TINY, *TINY_ALGO["dqn"], f"trainer.collector={kind}",
                        f"trainer.collector_workers={workers}", *extra])


def collector_for(cfg, total: int):
    from uwrl.build import make_algo, make_env
    from uwrl.train.collectors import make_collector

    env = make_env(cfg, cfg.trainer.num_envs, seed=cfg.seed)
    algo = make_algo(cfg, env)
    return env, make_collector(cfg, env, algo.policy, total, 0, init_random_frames=0)


def assert_continues(prev, batch, obs_key: str) -> None:
    """Each row is one env in time order: step t+1 starts where step t ended unless t ended an
    episode, and a batch starts where the previous one ended (the EpisodeTracker relies on it)."""
    obs, nxt, done = batch[obs_key].numpy(), batch["next", obs_key].numpy(), batch["next", "done"][..., 0].numpy()
    keep = ~done[:, :-1]
    assert np.array_equal(obs[:, 1:][keep], nxt[:, :-1][keep])
    if prev is not None:
        p_next, p_done = prev["next", obs_key].numpy()[:, -1], prev["next", "done"][..., 0].numpy()[:, -1]
        assert np.array_equal(obs[:, 0][~p_done], p_next[~p_done])


def test_bad_collector_settings_fail_with_the_fix():
    from uwrl import config

    with pytest.raises(ValueError, match="local, multiprocess or ray"):
        config.validate(compose_cfg([f"exp={EXP}", "trainer.collector=threads"]))
    with pytest.raises(ValueError, match="trainer.collector=multiprocess or ray"):
        config.validate(compose_cfg([f"exp={EXP}", "trainer.collector_workers=2"]))
    with pytest.raises(ValueError, match="multiple of trainer.collector_workers"):
        config.validate(compose_cfg([f"exp={EXP}", "trainer.collector=ray", "trainer.num_envs=8",
                                     "trainer.collector_workers=3"]))
    with pytest.raises(ValueError, match="trainer.curriculum.enabled=false"):   # refused when the config is checked
        config.validate(compose_cfg(["exp=auv_waypoint_ppo", "trainer.collector=multiprocess",
                                     "trainer.collector_workers=2"]))
    with pytest.raises(ValueError, match="fix: trainer.collector=multiprocess"):
        config.validate(compose_cfg([f"exp={EXP}", "trainer.collector_sync=false"]))
    with pytest.raises(ValueError, match="fix: trainer.collector_sync=true"):    # on-policy needs current weights
        config.validate(compose_cfg(["exp=auv_waypoint_a2c", "trainer.collector=multiprocess",
                                     "trainer.collector_workers=2", "trainer.collector_sync=false"]))


@pytest.mark.slow
def test_a_bad_collector_on_the_command_line_is_one_clean_message():
    proc = run_cli("train", f"exp={EXP}", "trainer.collector_workers=2", "logger.progress=false", timeout=120)
    assert_clean_failure(proc, "collector_workers", "trainer.collector=multiprocess")


def test_worker_seeds_are_distinct_and_the_first_is_the_runs():
    from uwrl.train.collectors import worker_seed

    from uwrl.splits import SPLITS

    assert worker_seed(7, 0, 2, 0, 0) == 7                    # the first steps collector=local's episodes
    assert worker_seed(7, 1, 2, 0, 0) == 7 + 500_000          # the other half of the train split
    seeds = {worker_seed(7, w, 4, f, g) for w in range(4) for f in (0, 5000) for g in (0, 1)}
    assert len(seeds) == 16                                   # resumed / rebuilt workers draw new scenes
    lo, hi = SPLITS["train"]
    assert all(lo <= s < hi for s in seeds) and worker_seed(hi - 1, 1, 2, 0, 0) == lo + 499_999


def test_multiprocess_batches_are_env_major_and_a_killed_worker_is_replaced(capfd):
    """Two worker processes, 2 envs each; worker 0 is SIGKILLed after the second batch: the
    collector is rebuilt and still delivers every frame asked for, each batch [4 envs, 8 steps]."""
    cfg = tiny_cfg("multiprocess")
    env, c = collector_for(cfg, total=6 * 32)
    frames, prev, shapes = 0, None, []
    for i, batch in enumerate(c):
        shapes.append(tuple(batch.shape))
        frames += batch.numel()
        assert_continues(prev, batch, env.obs_key)
        prev = batch
        if i == 1:
            worker = c.inner.procs[0]
            os.kill(worker.pid, signal.SIGKILL)
            worker.join(10)                            # dead before the weights go out (see WorkerCollector)
            prev = None                                # the rebuilt workers start new episodes
    assert shapes == [(4, 8)] * 6 and frames == 6 * 32
    assert c.restarts == 1 and c.inner is None         # replaced once, shut down at the end
    err = capfd.readouterr().err
    assert "collector lost worker 0 (signal 9)" in err and "rebuilding its 2 workers" in err


def test_asynchronous_workers_deliver_env_major_batches_that_continue_in_time():
    """collector_sync=false: the workers' batches arrive in any order; each yielded batch is every
    worker's next one in worker order, so each row is still one env in time order."""
    cfg = tiny_cfg("multiprocess", extra=["trainer.collector_sync=false"])
    env, c = collector_for(cfg, total=6 * 32)
    frames, prev, shapes = 0, None, []
    for batch in c:
        shapes.append(tuple(batch.shape))
        frames += batch.numel()
        assert_continues(prev, batch, env.obs_key)
        prev = batch
    assert shapes == [(4, 8)] * 6 and frames == 6 * 32 and c.inner is None


@pytest.mark.slow
def test_a_run_with_two_asynchronous_worker_processes_trains(train_tiny):
    final, run_dir = train_tiny(EXP, ["trainer.collector=multiprocess", "trainer.collector_workers=2",
                                      "trainer.collector_sync=false", "trainer.total_frames=320"])
    history = json.loads((run_dir / "history.json").read_text())
    assert max(r["frames"] for r in history if "frames" in r) == 320
    assert any("train/loss" in r for r in history)
    assert 0.0 <= final["eval/success_rate"] <= 1.0


@pytest.mark.slow
def test_a_run_with_two_worker_processes_trains(train_tiny):
    final, run_dir = train_tiny(EXP, ["trainer.collector=multiprocess", "trainer.collector_workers=2",
                                      "trainer.total_frames=320"])
    history = json.loads((run_dir / "history.json").read_text())
    assert max(r["frames"] for r in history if "frames" in r) == 320
    assert any("train/loss" in r for r in history)
    assert 0.0 <= final["eval/success_rate"] <= 1.0 and (run_dir / "checkpoints/last.pt").exists()


@pytest.mark.slow
def test_an_on_policy_run_with_two_worker_processes_trains(train_tiny):
    final, run_dir = train_tiny("auv_waypoint_a2c", ["trainer.collector=multiprocess", "trainer.collector_workers=2",
                                                     "trainer.curriculum.enabled=false"])
    history = json.loads((run_dir / "history.json").read_text())
    assert max(r["frames"] for r in history if "frames" in r) == 256
    assert any("train/loss_objective" in r for r in history) and np.isfinite(final["eval/final_distance"])


@pytest.mark.slow
def test_a_run_with_two_ray_actors_trains(train_tiny):
    import ray

    final, run_dir = train_tiny(EXP, ["trainer.collector=ray", "trainer.collector_workers=2",
                                      "trainer.total_frames=320"])
    assert not ray.is_initialized()                    # the local head started for the run is stopped
    history = json.loads((run_dir / "history.json").read_text())
    assert max(r["frames"] for r in history if "frames" in r) == 320
    assert any("train/loss" in r for r in history)
    assert 0.0 <= final["eval/success_rate"] <= 1.0


@pytest.mark.slow
def test_a_killed_ray_actor_is_replaced(capfd):
    import ray

    cfg = tiny_cfg("ray")
    env, c = collector_for(cfg, total=5 * 32)
    frames, prev = 0, None
    for i, batch in enumerate(c):
        assert tuple(batch.shape) == (4, 8)
        assert_continues(prev, batch, env.obs_key)
        prev = batch
        frames += batch.numel()
        if i == 1:
            actor = c.inner.remote_collectors[1]
            os.kill(ray.get(actor.__ray_call__.remote(lambda self: os.getpid())), signal.SIGKILL)
            prev = None
    assert frames == 5 * 32 and c.restarts == 1
    assert not ray.is_initialized()
    assert "collector lost a Ray actor" in capfd.readouterr().err


@pytest.mark.slow
def test_a_multiprocess_run_resumes(train_tiny, tmp_path):
    workers = ["trainer.collector=multiprocess", "trainer.collector_workers=2"]
    _, run_dir = train_tiny(EXP, [*workers, "trainer.total_frames=192"])
    before = json.loads((run_dir / "history.json").read_text())
    train_tiny(EXP, [*workers, "trainer.total_frames=384", f"resume={run_dir}"], run_dir=tmp_path / "hydra-new")
    after = json.loads((run_dir / "history.json").read_text())
    assert after[:len(before)] == before                          # the curve goes on, not restarts
    frames = [r["frames"] for r in after]
    assert frames == sorted(frames) and frames[-1] == 384


@pytest.mark.slow
def test_sigterm_to_a_multiprocess_run_checkpoints_and_leaves_no_worker(tmp_path):
    import subprocess
    import sys
    import time

    import psutil

    from uwrl.cli.common import CONF_DIR

    over = [o for o in TINY if not o.startswith("trainer.total_frames")] + TINY_ALGO["dqn"] + [
        "trainer.total_frames=1000000", "trainer.collector=multiprocess", "trainer.collector_workers=2",
        f"hydra.run.dir={tmp_path}/run"]
    p = subprocess.Popen([sys.executable, "-m", "uwrl.cli.train", f"exp={EXP}", *over], cwd=CONF_DIR.parent,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    deadline = time.time() + 180
    while time.time() < deadline and not (tmp_path / "run" / "history.json").exists():
        time.sleep(0.5)
    children = psutil.Process(p.pid).children(recursive=True)
    assert len(children) >= 2                                     # the two workers (and spawn's tracker)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert "Traceback" not in err and "collector lost" not in err
    assert (tmp_path / "run" / "checkpoints" / "last.pt").exists()
    time.sleep(2)
    assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
