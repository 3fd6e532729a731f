"""Resume never destroys: the earlier recording stays byte for byte until the resumed run's own
first chunk is closed, a damaged one is continued as far as it reads and kept aside, and a
resume that fails leaves the run directory as it found it."""
import collections
import time

import numpy as np
import pytest
from mcap.reader import SeekingReader
from omegaconf import OmegaConf

from conftest import TINY, TINY_ALGO, assert_clean_failure, compose_cfg, run_cli
from uwrl.cli.common import CONF_DIR
from uwrl.recording import RunReader, RunRecorder


def _contents(path) -> collections.Counter:
    """Every readable message as (topic, log time, payload bytes)."""
    return collections.Counter((topic, t, bytes(data)) for _, topic, t, data in RunReader(path, warn=False).raw_messages())


def _damage_a_chunk(path) -> bytes:
    """Flip one byte inside the compressed data of the middle chunk; returns the damaged file's bytes."""
    with open(path, "rb") as f:
        chunks = SeekingReader(f).get_summary().chunk_indexes
    assert len(chunks) >= 3, "a run this short should still close several chunks"
    c = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    data[c.chunk_start_offset + c.chunk_length // 2] ^= 0xFF
    path.write_bytes(data)
    return bytes(data)


def _files(run) -> dict:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


def _recorded_run(run, n_episodes=8):
    """A run directory as a killed-and-checkpointed run leaves it: config.yaml and a run.mcap of
    several chunks (its own format, written by the recorder), so Run can resume it."""
    run.mkdir(parents=True, exist_ok=True)
    cfg = compose_cfg(["exp=arm_dqn_a", *TINY, *TINY_ALGO["dqn"], "logger.chunk_seconds=0.05"])
    (run / "config.yaml").write_text(OmegaConf.to_yaml(cfg, resolve=True))
    with RunRecorder(run / "run.mcap", chunk_size=2048) as rec:
        for e in range(n_episodes):
            t0 = (e + 1) * 10**9
            rec.begin_episode(e, "eval", log_time_ns=t0)
            for s in range(20):
                rec.step(t0 + s + 1, e, s, 1, 0.5, s == 19, extra={"state": np.full(8, e + s / 20).tolist()})
            rec.end_episode(e, {"success": False}, log_time_ns=t0 + 30)
    return cfg


def _wait_for(cond, seconds=10.0):
    deadline = time.monotonic() + seconds
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.02)
    return cond()


def test_resume_keeps_the_damaged_file_until_its_own_first_chunk_is_closed(tmp_path, capsys):
    from uwrl.train.run import Run

    run = tmp_path / "run"
    cfg = _recorded_run(run)
    damaged = _damage_a_chunk(run / "run.mcap")
    readable = _contents(run / "run.mcap")
    config_before = (run / "config.yaml").read_bytes()
    with Run(run, cfg, resume=True) as r:
        note = capsys.readouterr().err.strip()
        assert "\n" not in note and str(run / "run.mcap") in note and "run.damaged.mcap" in note
        time.sleep(0.2)                                   # copied chunks are closed, none of its own yet
        assert (run / "run.mcap").read_bytes() == damaged and not (run / "run.damaged.mcap").exists()
        assert (run / "config.yaml").read_bytes() == config_before
        r.log(500, {"train/loss": 1.0})                   # its own first message: closed within 0.05 s
        assert _wait_for(lambda: (run / "run.damaged.mcap").exists())
        assert (run / "run.damaged.mcap").read_bytes() == damaged and not (run / "run.resume.mcap").exists()
        assert not readable - _contents(run / "run.mcap")   # everything readable is already there
    first = _contents(run / "run.mcap")
    assert RunReader(run / "run.mcap", warn=False).loss is None and not readable - first

    with Run(run, cfg, resume=True) as r:                 # a second resume of the now sound file
        assert capsys.readouterr().err == ""
        r.save({"frames": 600})                           # a checkpoint commits the resume too
        assert not (run / "run.resume.mcap").exists()
        r.log(600, {"train/loss": 0.5})
    second = _contents(run / "run.mcap")
    assert not first - second and sum(second.values()) == sum(first.values()) + 1
    assert (run / "run.damaged.mcap").read_bytes() == damaged and not (run / "run.damaged-2.mcap").exists()


@pytest.mark.parametrize("damage", [False, True])
def test_a_resume_that_records_nothing_leaves_the_directory_as_found(tmp_path, damage):
    from uwrl.train.run import Run

    run = tmp_path / "run"
    cfg = _recorded_run(run)
    if damage:
        _damage_a_chunk(run / "run.mcap")
    before = _files(run)
    with pytest.raises(ValueError, match="set-up failed"):
        with Run(run, cfg, resume=True):
            time.sleep(0.2)
            raise ValueError("set-up failed")
    assert _files(run) == before


@pytest.mark.slow
def test_a_damaged_recording_survives_two_resumes(train_tiny, tmp_path, capsys):
    _, run = train_tiny(extra=["trainer.total_frames=192", "logger.chunk_seconds=0.05"])
    mcap = run / "run.mcap"
    damaged = _damage_a_chunk(mcap)
    readable = _contents(mcap)
    assert RunReader(mcap, warn=False).loss and sum(readable.values()) > 0
    capsys.readouterr()

    train_tiny(extra=["trainer.total_frames=320", f"resume={run}"], run_dir=tmp_path / "hydra-1")
    notes = [ln for ln in capsys.readouterr().err.splitlines() if "run.damaged.mcap" in ln]
    assert len(notes) == 1 and str(mcap) in notes[0] and "run.damaged.mcap" in notes[0], notes
    assert (run / "run.damaged.mcap").read_bytes() == damaged        # the original, byte for byte
    first = _contents(mcap)
    assert RunReader(mcap, warn=False).loss is None                  # the continued file is sound
    assert not readable - first and sum(first.values()) > sum(readable.values())

    train_tiny(extra=["trainer.total_frames=448", f"resume={run}"], run_dir=tmp_path / "hydra-2")
    second = _contents(mcap)
    assert not readable - second and not first - second and sum(second.values()) > sum(first.values())
    assert (run / "run.damaged.mcap").read_bytes() == damaged and not (run / "run.damaged-2.mcap").exists()
    assert not (run / "run.resume.mcap").exists()


@pytest.mark.slow
def test_a_resume_that_fails_in_set_up_leaves_the_directory_as_found(train_tiny, tmp_path, monkeypatch):
    import uwrl.train.loop as loop

    _, run = train_tiny(extra=["trainer.total_frames=192", "logger.chunk_seconds=0.05"])
    _damage_a_chunk(run / "run.mcap")
    before = _files(run)

    def broken_build(*args, **kwargs):
        raise ValueError("the environment could not be built")

    monkeypatch.setattr(loop, "build", broken_build)     # the trainers' set-up builds through it
    with pytest.raises(ValueError, match="could not be built"):
        train_tiny(extra=["trainer.total_frames=320", f"resume={run}"], run_dir=tmp_path / "hydra-new")
    assert _files(run) == before


def _cli_resume(run, *extra):
    return run_cli("train", "exp=arm_dqn_a", *TINY, *TINY_ALGO["dqn"], "trainer.total_frames=320",
                   f"resume={run}", *extra, cwd=CONF_DIR.parent)


@pytest.mark.slow
def test_make_train_resume_of_a_damaged_run_says_so_in_one_line(train_tiny):
    _, run = train_tiny(extra=["trainer.total_frames=192", "logger.chunk_seconds=0.05"])
    _damage_a_chunk(run / "run.mcap")
    proc = _cli_resume(run)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if "run.damaged.mcap" in ln]
    assert len(notes) == 1 and "run.mcap" in notes[0] and "damaged chunk" in notes[0] and "run.damaged.mcap" in notes[0]


def test_make_train_resume_of_a_damaged_run_with_a_broken_checkpoint_fails_cleanly(tmp_path):
    run = tmp_path / "run"
    _recorded_run(run)
    _damage_a_chunk(run / "run.mcap")
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "last.pt").write_bytes(b"not a checkpoint")
    before = _files(run)
    assert_clean_failure(_cli_resume(run), "last.pt", "fix:")
    assert _files(run) == before


def test_the_interrupt_hint_names_the_experiment_and_the_run(tmp_path, capsys):
    import signal

    from uwrl.train.loop import interrupted
    from uwrl.train.run import Interrupted, Run

    run = Run(tmp_path, compose_cfg(["exp=auv_waypoint_ppo", "logger.record=false"]))
    saved = []
    with pytest.raises(SystemExit) as stop:
        interrupted(Interrupted(signal.SIGINT), run, 1234, checkpoint=lambda: saved.append(True))
    assert stop.value.code == 128 + signal.SIGINT and saved == [True]
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f'make train EXP=auv_waypoint_ppo ARGS="resume={tmp_path}"' in err


def test_two_runs_given_one_directory_each_keep_their_own(train_tiny, tmp_path, capsys):
    # Hydra names a run directory by the second it started: a second run into it must not overwrite
    # the first's recording, checkpoint or config
    shared = tmp_path / "2026-01-01_00-00-00"
    train_tiny("arm_random", run_dir=shared)
    first = {p.name: p.read_bytes() for p in shared.iterdir() if p.is_file()}
    train_tiny("arm_random", extra=["seed=1"], run_dir=shared)
    assert {p.name: p.read_bytes() for p in shared.iterdir() if p.is_file()} == first
    moved = tmp_path / "2026-01-01_00-00-00-2"
    assert (moved / "metrics.json").is_file() and "seed: 1" in (moved / "config.yaml").read_text()
    assert str(moved) in capsys.readouterr().err
