"""A run directory and everything that outlives the process: resolved config, MCAP recording,
checkpoints, metrics history, curves, the final table. One home for all trainers."""
from __future__ import annotations

import math
import os
import random
import re
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from uwrl.recording.writer import LoggerConfig
from uwrl.jsonio import dump_json
from uwrl.recording import RecordingError, RunReader, RunRecorder
from uwrl.recording.tracking import Trackers
from uwrl.versions import package_versions


class Interrupted(Exception):
    """SIGINT / SIGTERM arrived; the trainer checkpoints and exits."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def rng_state() -> dict:
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_state(s: dict) -> None:
    random.setstate(s["python"])
    np.random.set_state(s["numpy"])
    torch.set_rng_state(s["torch"])


class Run:
    """Owns ``run_dir``: ``config.yaml``, ``run.mcap``, ``checkpoints/``, ``history.json``,
    ``metrics.json``, ``curves.png``."""

    def __init__(self, run_dir: Path, cfg, resume: bool = False):
        """A resumed run writes its recording to ``run.resume.mcap`` beside the untouched
        ``run.mcap`` and swaps it in (``_commit_resume``) once its own first message is in a
        closed chunk, or at a checkpoint; a resume that fails before that leaves the directory
        as it found it."""
        self.dir = Path(run_dir)
        self.cfg = cfg
        self.ckpt_dir = self.dir / "checkpoints"
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        self.history: list[dict] = []
        self._reasons: dict[str, str] = {}
        self.episode_id = 0
        self._log_end = 0
        self.t_start = time.time()
        self.wall_before = 0.0
        self._old_handlers = {}
        self._copied_next_id = 0
        self.mcap_path = self.dir / "run.mcap"
        self._staged = None               # the resumed recording, until it replaces run.mcap
        self._aside = None                # where a damaged run.mcap is kept when the resume takes
        self._resume_pending = resume
        self._commit_lock = threading.Lock()
        if not resume:
            self._write_config()
        self.trackers = Trackers(self.dir, cfg)   # TensorBoard / MLflow beside the MCAP record, when listed
        lg = cfg.logger
        self.recorder = None
        if not lg.record:
            return
        meta = {"config": {"yaml": OmegaConf.to_yaml(cfg, resolve=True)}, "versions": package_versions(),
                "task": {k: str(v) for k, v in OmegaConf.to_container(cfg.task, resolve=True).items()}}
        old = self._previous_recording() if resume else None
        path = self.mcap_path
        if resume and self.mcap_path.exists():
            path = self._staged = self.dir / "run.resume.mcap"
        chunk_seconds = lg.get("chunk_seconds") or LoggerConfig.chunk_seconds   # runs saved before the setting
        self.recorder = RunRecorder(path, metadata=meta, budget_mb=lg.budget_mb, chunk_seconds=chunk_seconds,
                                    on_chunk=self._chunk_closed)
        if old is not None:
            try:
                self.recorder.copy_from(old)
            except BaseException:         # a full disk, a signal: the run directory stays as it was
                self.close()
                raise
            self._copied_next_id = max((e["episode"] for e in old.episodes()), default=-1) + 1

    def _write_config(self) -> None:
        (self.dir / "config.yaml").write_text(OmegaConf.to_yaml(self.cfg, resolve=True))

    def _previous_recording(self) -> RunReader | None:
        """The run.mcap a resume continues; a damaged one gives what it can (the original is kept
        aside, never deleted) and one line saying so."""
        if not self.mcap_path.exists():
            return None
        try:
            old = RunReader(self.mcap_path, warn=False)
        except RecordingError as e:
            old, loss = None, str(e).split(" (fix:")[0]
        else:
            loss = old.loss
        if loss is None:
            return old
        if old is not None and not old.damaged:   # a killed run's file: everything in it is copied
            print(f"uwrl: {loss}; the resumed run continues with all of them", file=sys.stderr)
            return old
        n = 1
        self._aside = self.dir / "run.damaged.mcap"
        while self._aside.exists():
            n += 1
            self._aside = self.dir / f"run.damaged-{n}.mcap"
        what = f"the {old.recovered} recovered messages" if old is not None else "an empty recording"
        print(f"uwrl: {loss}; the resumed run continues with {what}, the damaged file is kept as "
              f"{self._aside.name}", file=sys.stderr)
        return old

    def _chunk_closed(self) -> None:
        if self._resume_pending and self.recorder is not None and self.recorder.messages_on_disk > 0:
            self._commit_resume()

    def _commit_resume(self) -> None:
        """The resume took: its config and recording replace the run's (the damaged original, if
        any, linked aside first, so at every moment a run.mcap holds everything)."""
        with self._commit_lock:          # pending until the last step, so a signal mid-way is retried at close
            if not self._resume_pending:
                return
            self._write_config()
            if self._staged is None:
                self._resume_pending = False
                return
            fd = os.open(self._staged, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            if self._aside is not None:
                try:
                    os.link(self.mcap_path, self._aside)
                except OSError:           # no hard links here (or a retry): a copy keeps it as well
                    shutil.copy2(self.mcap_path, self._aside)
            os.replace(self._staged, self.mcap_path)
            self.recorder.path = self.mcap_path
            self._staged = None
            self._resume_pending = False

    # -- signals ------------------------------------------------------------------------------
    def __enter__(self):
        def handler(signum, frame):
            raise Interrupted(signum)

        for s in (signal.SIGINT, signal.SIGTERM):
            self._old_handlers[s] = signal.signal(s, handler)
        return self

    def __exit__(self, *exc):
        for s, h in self._old_handlers.items():
            signal.signal(s, h)
        self.close()
        return False

    def close(self) -> None:
        """Close the recording; a resume that recorded nothing of its own is undone."""
        self.trackers.close()
        if self.recorder is not None:
            self.recorder.close()
        if self._resume_pending and self.recorder is not None and self.recorder.messages_on_disk > 0:
            self._commit_resume()
        elif self._staged is not None and self._resume_pending:
            self._staged.unlink(missing_ok=True)
            self._staged = None

    def flush_recording(self, fsync: bool = False) -> None:
        """Close the recording's open chunk (after an evaluation, at a checkpoint) so a killed
        run keeps what it holds."""
        if self.recorder is not None:
            self.recorder.close_chunk(fsync=fsync)

    # -- metrics ------------------------------------------------------------------------------
    @property
    def wall(self) -> float:
        return self.wall_before + time.time() - self.t_start

    def log(self, frames: int, values: dict[str, float], curve: bool = True) -> None:
        """Scalars to the MCAP file and, when ``curve``, to the learning curves (the final test
        evaluation is not a point of the curve: it lives in metrics.json)."""
        if self.recorder is not None:
            self._log_end = max(time.time_ns(), self._log_end + 1)
            self.recorder.scalars(self._log_end, frames, values)
        self.trackers.scalars(frames, values)
        if curve:
            self.history.append({"frames": int(frames), "wall_s": round(self.wall, 2), **{k: float(v) for k, v in values.items()}})
            self._reasons.update(undefined_reasons(values))
            dump_json(self.dir / "history.json", self.history, reasons=self._reasons)

    # -- checkpoints --------------------------------------------------------------------------
    def save(self, state: dict, buffer=None) -> Path:
        """Atomic: write beside, then rename, so a kill mid-save keeps the previous one. The
        recording's open chunk is closed first: what a checkpoint has seen is on disk."""
        self.flush_recording(fsync=True)
        path = self.ckpt_dir / "last.pt"
        tmp = self.ckpt_dir / "last.pt.tmp"
        state = {**state, "history": self.history, "episode_id": self.episode_id, "wall_s": self.wall,
                 "rng": rng_state(), "format": "uwrl-checkpoint-1"}
        torch.save(state, tmp)
        if buffer is not None and len(buffer) > 0:
            bdir, btmp = self.ckpt_dir / "buffer", self.ckpt_dir / "buffer.tmp"
            shutil.rmtree(btmp, ignore_errors=True)
            buffer.dumps(btmp)
            shutil.rmtree(bdir, ignore_errors=True)
            btmp.rename(bdir)
        tmp.replace(path)
        if self._resume_pending:
            self._commit_resume()
        return path

    def drop_buffer(self) -> None:
        """A finished run's buffer is gigabytes; resume of a finished run starts a fresh one."""
        shutil.rmtree(self.ckpt_dir / "buffer", ignore_errors=True)

    @staticmethod
    def load(run_dir: Path) -> dict:
        path = Path(run_dir) / "checkpoints" / "last.pt"
        if not path.is_file():
            raise FileNotFoundError(f"no checkpoint at {path} (fix: pass a run directory that has checkpoints/last.pt)")
        try:
            state = torch.load(path, map_location="cpu", weights_only=False)   # a GPU run's checkpoint loads anywhere
        except Exception as e:  # corrupt / foreign file
            raise ValueError(f"checkpoint {path} is unreadable ({type(e).__name__}); fix: resume from another run") from None
        if not isinstance(state, dict) or state.get("format") != "uwrl-checkpoint-1":
            raise ValueError(f"{path} is not a uwrl checkpoint (fix: pass a run directory written by uwrl)")
        return state

    def restore(self, state: dict) -> None:
        self.history = list(state["history"])
        # episodes recorded after that checkpoint were copied too: never reuse their ids
        self.episode_id = max(int(state["episode_id"]), self._copied_next_id)
        self.wall_before = float(state["wall_s"])
        set_rng_state(state["rng"])

    # -- episodes -----------------------------------------------------------------------------
    def record_episode(self, kind: str, ep: dict, frames: int, camera_topic: str, pose_topics) -> bool:
        """Write one finished episode (frames, poses, steps) as a contiguous block; skipped as a
        whole when it would not fit the budget."""
        rec = self.recorder
        if rec is None:
            return False
        images = ep["frames"] if camera_topic else []
        maps = ep.get("images") or []  # per state: {topic: image} beside the camera (depth maps, drawings)
        n_steps = len(ep["pose"])      # states s_0 .. s_T (images, when there are any, likewise)
        approx = (sum(im.size for im in images) + sum(a.nbytes for m in maps for a in m.values())) // 3 + 200 * n_steps
        if not rec.has_room(approx):
            return False
        eid = self.episode_id
        self.episode_id += 1
        enc = None if self.cfg.logger.image_encoding == "raw" else self.cfg.logger.image_encoding
        dt = 1_000_000  # 1 ms per step on the log clock; episodes never overlap in log time
        t = max(time.time_ns(), self._log_end + dt)
        self._log_end = t + (n_steps + 1) * dt
        rec.begin_episode(eid, kind, {"frames": frames, **{k: ep[k] for k in ("seed_split", "index", "domain") if k in ep}},
                          log_time_ns=t)
        for topic, boxes in (ep.get("scene") or {}).items():   # static geometry, once, at the first step
            rec.boxes(topic, t + dt, boxes[:, :3], boxes[:, 7:10], boxes[:, 3:7], boxes[:, 10:14])
        for s in range(n_steps):
            ts = t + (s + 1) * dt
            if images:   # a float camera (a depth observation) stays raw 32FC1: png/jpeg hold integers only
                rec.image(camera_topic, ts, images[s], frame_id="camera",
                          encoding=enc if images[s].dtype == np.uint8 else None)
            for topic, a in (maps[s] if s < len(maps) else {}).items():   # 16-bit depth and uint8 as PNG
                rec.image(topic, ts, a, frame_id="camera", encoding=None if enc is None else "png")
            for topic, pts in pose_topics(ep["pose"][s]).items():
                if len(pts) == 1:
                    rec.pose(topic, ts, pts[0], (0, 0, 0, 1))
                else:
                    rec.poses(topic, ts, pts)
            if s < len(ep["action"]):
                q = ep["q"][s]
                state = ep.get("state")
                rec.step(ts, eid, s, ep["action"][s], ep["reward"][s], ep["done"][s], q_values=q,
                         extra={"state": np.asarray(state[s]).tolist()} if state else None)
        rec.end_episode(eid, {"return": ep["ret"], "success": ep["success"], "steps": len(ep["action"])},
                        log_time_ns=self._log_end)
        return True

    def record_frames(self, kind: str, frames: int, images: list[dict[str, np.ndarray]],
                      values: list[dict[str, float]], info: dict | None = None) -> bool:
        """Example frames as one episode block (e.g. a perception model's RGB, ground truth and
        prediction, side by side in ``make replay``): step s carries ``images[s]`` ({topic: image})
        and the scalars ``values[s]`` (the replay's time series). uint8 images take the logger's
        encoding, others (float32 depth) go raw. Skipped as a whole when over the budget."""
        rec = self.recorder
        if rec is None or not images:
            return False
        if not rec.has_room(sum(a.nbytes for im in images for a in im.values()) // 3 + 200 * len(images)):
            return False
        eid = self.episode_id
        self.episode_id += 1
        enc = None if self.cfg.logger.image_encoding == "raw" else self.cfg.logger.image_encoding
        dt = 1_000_000
        t = max(time.time_ns(), self._log_end + dt)
        self._log_end = t + (len(images) + 1) * dt
        rec.begin_episode(eid, kind, {"frames": frames, **(info or {})}, log_time_ns=t)
        for s, (ims, vals) in enumerate(zip(images, values)):
            ts = t + (s + 1) * dt
            for topic, a in ims.items():
                rec.image(topic, ts, a, frame_id="camera", encoding=enc if a.dtype == np.uint8 else None)
            rec.step(ts, eid, s, [], 0.0, s == len(images) - 1, extra={k: float(v) for k, v in vals.items()})
        rec.end_episode(eid, {"return": 0.0, "steps": len(images), **(info or {})}, log_time_ns=self._log_end)
        return True

    # -- the end ------------------------------------------------------------------------------
    def finish(self, final: dict[str, float], settings: dict) -> None:
        out = {**final, "frames": self.history[-1]["frames"] if self.history else 0,
               "wall_s": round(self.wall, 1), "task": settings}
        dump_json(self.dir / "metrics.json", out, indent=2, reasons=undefined_reasons(out))
        self.trackers.final(out)
        from uwrl.train.plots import plot_curves

        plot_curves(self.history, self.dir / "curves.png", title=f"{self.cfg.exp_name} (seed {self.cfg.seed})",
                    settings=settings)


def undefined_reasons(values: dict) -> dict[str, str]:
    """Why a metric is undefined (NaN), for the metrics whose value alone does not say; the
    JSON files carry it beside the null."""
    out = {}
    for k, v in values.items():
        m = re.fullmatch(r"(.*)time_to_(\w+)", k)
        if m and isinstance(v, float) and math.isnan(v):
            out[k] = f"no episode came within {m.group(2)} of its goal"
    return out


def print_table(title: str, rows: dict[str, float], settings: dict | None = None, file=None) -> None:
    """A short aligned table: metric | value, then the task settings behind it (to ``file``, by
    default the sys.stdout of the moment of the call)."""
    file = sys.stdout if file is None else file
    width = max(len(k) for k in rows) if rows else 10
    print(f"\n{title}", file=file)
    print(f"  {'metric'.ljust(width)}  value", file=file)
    print(f"  {'-' * width}  --------", file=file)
    for k, v in rows.items():
        print(f"  {k.ljust(width)}  {v:.4g}" if isinstance(v, float) else f"  {k.ljust(width)}  {v}", file=file)
    if settings:
        print("  task: " + ", ".join(f"{k}={v}" for k, v in settings.items()), file=file)
