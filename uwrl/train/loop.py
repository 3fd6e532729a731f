"""What every trainer's loop shares: training-episode bookkeeping, evaluation into the run's
recording, the final test evaluation and the interrupt path. The trainers (offpolicy,
onpolicy) keep only what differs: how a batch becomes gradient steps."""
from __future__ import annotations

import collections
import sys
import time

import numpy as np

from tqdm import tqdm

from uwrl.train.episodes import EpisodeBuilder
from uwrl.train.evaluate import run_episodes
from uwrl.registry import TRAINERS
from uwrl.train.run import Interrupted, Run, print_table
from uwrl.checks import require
from dataclasses import dataclass, field
from typing import Any


@dataclass
class TrainerConfig:
    total_frames: int = 200_000
    num_envs: int = 8
    frames_per_batch: int = 32            # frames per collector iteration, all envs together
    eval_every_frames: int = 20_000
    eval_episodes: int = 50               # periodic evaluation, validation seeds
    final_eval_episodes: int = 100        # final evaluation, test seeds
    checkpoint_every_frames: int = 50_000
    save_buffer: bool = True              # periodic/interrupt checkpoints keep the replay buffer (resume needs it)
    keep_buffer_at_end: bool = False      # a finished run drops it (gigabytes); resuming it refills a fresh one
    # extra final evaluations: name -> {episodes: n, task: {task overrides}} (e.g. the seed's fixed test)
    scenarios: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require(self.total_frames > 0, f"trainer.total_frames must be > 0 (got {self.total_frames}); set a positive budget")
        require(self.num_envs > 0 and self.frames_per_batch > 0, "trainer.num_envs and frames_per_batch must be > 0")
        require(self.frames_per_batch % self.num_envs == 0,
               f"trainer.frames_per_batch ({self.frames_per_batch}) must be a multiple of trainer.num_envs ({self.num_envs})")
        require(self.checkpoint_every_frames > 0, "trainer.checkpoint_every_frames must be > 0")
        require(self.eval_every_frames > 0 and self.eval_episodes > 0 and self.final_eval_episodes > 0,
               "trainer: eval_every_frames, eval_episodes and final_eval_episodes must be > 0")


@dataclass
class EvaluateTrainerConfig:
    """Non-learned policies: nothing to train; the final evaluation only (``split`` val for tuning)."""
    final_eval_episodes: int = 1000
    split: str = "test"
    scenarios: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require(self.final_eval_episodes > 0, "trainer.final_eval_episodes must be > 0")
        require(self.split in ("val", "test"), f"trainer.split must be val or test (got {self.split})")


def restore_replay(run: Run, algo, resume_state: dict | None) -> None:
    """A resumed replay-based run reloads its buffer; a finished run dropped it, so it goes on empty."""
    if resume_state is None:
        return
    bdir = run.ckpt_dir / "buffer"
    if bdir.is_dir():
        algo.buffer.loads(bdir)
    else:
        print(f"uwrl: {bdir} missing (the run had finished); resuming with an empty replay buffer", file=sys.stderr)


def frame_bar(cfg, frames: int) -> tqdm:
    """The training progress bar over frames (sparse when stderr is not a terminal)."""
    return tqdm(total=cfg.trainer.total_frames, initial=frames, unit="fr", dynamic_ncols=True,
                disable=not cfg.logger.progress, desc=cfg.exp_name, file=sys.stderr,
                mininterval=1.0 if sys.stderr.isatty() else 30.0)


def last_eval_success(run: Run) -> float:
    """The latest validation success of a (resumed) run, for the bar; NaN before the first."""
    return next((r["eval/success_rate"] for r in reversed(run.history) if "eval/success_rate" in r), float("nan"))


class EpisodeTracker:
    """Returns/successes of finished training episodes, and env 0's episodes for recording."""

    def __init__(self, n: int, record_fraction: float, seed: int, obs_key: str, camera_frame=None):
        """``camera_frame(obs row) -> image`` (the core's) when the task has a camera, else None."""
        self.ret = np.zeros(n)
        self.success = np.zeros(n, bool)
        self.recent = collections.deque(maxlen=100)
        self.fraction, self.obs_key, self.frame = record_fraction, obs_key, camera_frame
        self.camera = camera_frame is not None
        self.rng = np.random.default_rng(seed + 7919)
        self.current = self._new()

    def _new(self) -> EpisodeBuilder | None:
        return None if self.rng.random() >= self.fraction else EpisodeBuilder(self.camera)

    def add(self, batch) -> list[dict]:
        """Consume a collected batch [envs, T] (rewards unscaled); returns env 0's finished recorded episodes."""
        reward = batch["next", "reward"][..., 0].numpy()
        done = batch["next", "done"][..., 0].numpy()
        succ = batch["next", "success"][..., 0].numpy()
        has_q = "action_value" in batch.keys()
        finished = []
        for t in range(reward.shape[1]):
            self.ret += reward[:, t]
            self.success |= succ[:, t]
            for i in np.flatnonzero(done[:, t]):
                self.recent.append((self.ret[i], self.success[i]))
            ep = self.current
            if ep is not None:
                o = batch[self.obs_key][0, t].numpy()
                ep.state(batch["pose"][0, t].numpy(), frame=self.frame(o) if self.camera else None,
                         state=None if self.camera else o)
                ep.step(batch["action"][0, t].tolist(), reward[0, t], done[0, t],
                        batch["action_value"][0, t].numpy() if has_q else None)
            if done[0, t]:
                if ep is not None:
                    o = batch["next", self.obs_key][0, t].numpy()
                    ep.state(batch["next", "pose"][0, t].numpy(), frame=self.frame(o) if self.camera else None)
                    finished.append(ep.end(self.ret[0], self.success[0]))
                self.current = self._new()
            self.ret[done[:, t]] = 0
            self.success[done[:, t]] = False
        return finished

    def stats(self) -> dict[str, float]:
        if not self.recent:
            return {}
        r = np.array(self.recent, dtype=float)
        return {"train/episode_return": float(r[:, 0].mean()), "train/success_rate": float(r[:, 1].mean())}


def build(cfg, run: Run, resume_state: dict | None):
    """Env (``trainer.num_envs`` in parallel) and algorithm, restored from ``resume_state`` when
    resuming; returns ``(env, algo, frames)``."""
    from uwrl.build import make_algo, make_env

    env = make_env(cfg, cfg.trainer.num_envs, seed=cfg.seed)
    algo = make_algo(cfg, env)
    frames = 0
    if resume_state is not None:
        algo.load_state_dict(resume_state["algo"])
        frames = int(resume_state["frames"])
        run.restore(resume_state)
        env.core.rng.bit_generator.state = resume_state["env_rng"]
    return env, algo, frames


def evaluate_into(cfg, run: Run, act, split: str, n: int, frames: int, prefix: str = "eval",
                  task_overrides: dict | None = None) -> dict[str, float]:
    """Evaluate ``act`` on ``n`` episodes of ``split``; record them (within the budget); return
    ``{prefix}/<metric>``."""
    keep = n if cfg.logger.eval_episodes_per_eval < 0 else min(n, cfg.logger.eval_episodes_per_eval)
    out = run_episodes(cfg, act, n, split, keep=keep, task_overrides=task_overrides)
    for ep in out["episodes"]:
        if not run.record_episode("eval", ep, frames, out["camera_topic"], out["pose_topics"]):
            break
    run.flush_recording()              # the evaluation's episodes survive a kill from here on
    return {f"{prefix}/{k}": v for k, v in out["metrics"].items()}


def validate(cfg, run: Run, act, frames: int) -> float:
    """The periodic validation on validation seeds, recorded and logged; its success rate for the bar."""
    m = evaluate_into(cfg, run, act, "val", cfg.trainer.eval_episodes, frames)
    run.log(frames, m)
    return m["eval/success_rate"]


def evaluate_final(cfg, run: Run, act, frames: int, n: int, split: str = "test") -> dict[str, float]:
    """``n`` episodes of ``split`` and every scenario of ``trainer.scenarios`` (test seeds)."""
    out = evaluate_into(cfg, run, act, split, n, frames)
    for name, sc in (cfg.trainer.get("scenarios") or {}).items():
        out.update(evaluate_into(cfg, run, act, "test", int(sc.get("episodes", 1)), frames,
                                 prefix=f"scenario/{name}", task_overrides=dict(sc.get("task", {}))))
    return out


def finish(cfg, run: Run, act, frames: int, settings: dict, checkpoint, drop_buffer: bool) -> dict:
    """Final evaluation on the test seeds (and every configured scenario), last checkpoint,
    metrics.json, curves and the table."""
    T = cfg.trainer
    split = T.get("split", "test")
    final = evaluate_final(cfg, run, act, frames, T.final_eval_episodes, split)
    checkpoint()                       # after the test episodes, so their ids are not reused
    if drop_buffer:
        run.drop_buffer()
    final.update({"eval/split": split, "eval/episodes": T.final_eval_episodes})
    run.log(frames, {k.replace("eval/", "test/"): v for k, v in final.items() if isinstance(v, float)}, curve=False)
    run.finish(final, settings)
    print_table(f"{cfg.exp_name}: final evaluation without exploration ({T.final_eval_episodes} {split} episodes, "
                f"{frames} frames, {run.wall / 60:.1f} min)", final, settings)
    print(f"run directory: {run.dir}")
    return final


def interrupted(e, run: Run, frames: int, checkpoint=None, bar=None, collector=None) -> None:
    """Checkpoint (when there is something to save), close the recording, one line, exit 128+sig."""
    if bar is not None:
        bar.close()
    if collector is not None:
        collector.shutdown()
    if checkpoint is None:
        run.close()
        print(f"uwrl: {e} during set-up; nothing to checkpoint yet", file=sys.stderr)
        raise SystemExit(128 + e.signum)
    checkpoint()
    run.close()
    print(f"uwrl: {e} at {frames} frames; checkpoint saved, recording closed. "
          f"Continue with: make train EXP={run.cfg.exp_name} ARGS=\"resume={run.dir}\"", file=sys.stderr)
    raise SystemExit(128 + e.signum)


class FrameTrainer:
    """The skeleton of every frame-based trainer: build the env and the algorithm (restored when
    resuming), then for each collected batch: learn from it, log a row every ``1/log_points`` of
    the budget, validate every ``trainer.eval_every_frames``, checkpoint every
    ``trainer.checkpoint_every_frames``; at the end the test evaluation, a last checkpoint and the
    table; on SIGINT/SIGTERM a checkpoint and the one-line resume hint.

    A trainer is the part that differs: ``collect`` (where batches come from: a TorchRL collector,
    or the core stepped directly), ``learn`` (how a batch becomes gradient steps) and ``row``
    (what its log rows add)."""

    log_points = 100                 # log rows over the run
    replay = True                    # the algorithm keeps a replay buffer (checkpointed, restored)

    def __init__(self, cfg, run: Run, resume_state: dict | None):
        self.cfg, self.run, self.resume_state = cfg, run, resume_state
        self.T, self.A = cfg.trainer, cfg.algo
        self.frames = 0
        self.collector = None

    # -- what a trainer defines ------------------------------------------------------------------
    def collect(self):
        """Yield batches of new frames, each already counted in ``self.frames`` and tracked."""
        raise NotImplementedError

    def learn(self, batch) -> None:
        raise NotImplementedError

    def row(self, seconds: float) -> dict:
        """What the trainer adds to a log row (``seconds`` since the last row)."""
        return {}

    def policy(self):
        """The action function evaluated (greedy by default)."""
        return self.algo.act_greedy

    def after_batch(self, metrics: dict | None) -> None:
        """After each batch; ``metrics`` the validation's when one ran."""

    def extra_state(self) -> dict:
        return {}

    # -- the shared parts ------------------------------------------------------------------------
    def setup(self) -> None:
        self.env, self.algo, self.frames = build(self.cfg, self.run, self.resume_state)
        self.core = self.env.core
        if self.replay:
            restore_replay(self.run, self.algo, self.resume_state)
        self.camera_topic, self.pose_topics = self.core.camera_topic, self.core.pose_topics
        self.tracker = EpisodeTracker(self.T.num_envs, self.cfg.logger.train_episode_fraction, self.cfg.seed,
                                      self.env.obs_key, self.core.camera_frame if self.camera_topic else None)
        self.settings = self.core.describe()     # the configured task (evaluations use it)

    def track(self, batch, frames: int) -> None:
        """Training episodes of env 0 into the recording (``frames``: the count they end at)."""
        for ep in self.tracker.add(batch):
            self.run.record_episode("train", ep, frames, self.camera_topic, self.pose_topics)

    def checkpoint(self, with_buffer: bool = True) -> None:
        state = {"algo": self.algo.state_dict(), "frames": self.frames, "env_rng": self.core.rng.bit_generator.state,
                 **self.extra_state()}
        self.run.save(state, self.algo.buffer if with_buffer and self.replay else None)

    def __call__(self) -> dict:
        cfg, run, T = self.cfg, self.run, self.T
        ready, bar = False, None
        try:
            self.setup()
            ready = True
            next_eval = (self.frames // T.eval_every_frames + 1) * T.eval_every_frames
            next_ckpt = (self.frames // T.checkpoint_every_frames + 1) * T.checkpoint_every_frames
            log_every = max(T.frames_per_batch, T.total_frames // self.log_points)
            next_log = (self.frames // log_every + 1) * log_every
            self.last_eval = last_eval_success(run)
            bar = frame_bar(cfg, self.frames)
            t_row, f_row = time.perf_counter(), self.frames
            for batch in self.collect():
                self.learn(batch)
                if self.frames >= next_log:
                    now = time.perf_counter()
                    fps = (self.frames - f_row) / max(now - t_row, 1e-9)
                    row = {"train/fps": fps, **self.row(now - t_row)}
                    t_row, f_row = now, self.frames
                    run.log(self.frames, row)
                    next_log += log_every
                    bar.set_postfix(fps=f"{fps:.0f}", eval_success=f"{self.last_eval:.2f}", refresh=False)
                metrics = None
                if self.frames >= next_eval:
                    metrics = evaluate_into(cfg, run, self.policy(), "val", T.eval_episodes, self.frames)
                    run.log(self.frames, metrics)
                    self.last_eval = metrics["eval/success_rate"]
                    next_eval += T.eval_every_frames
                    bar.set_postfix(eval_success=f"{self.last_eval:.2f}", refresh=False)
                self.after_batch(metrics)
                if self.frames >= next_ckpt:
                    self.checkpoint(T.save_buffer)
                    next_ckpt += T.checkpoint_every_frames
                bar.update(self.frames - bar.n)
            if self.collector is not None:
                self.collector.shutdown()
                self.collector = None
            bar.close()
            return finish(cfg, run, self.policy(), self.frames, self.settings, lambda: self.checkpoint(with_buffer=False),
                          drop_buffer=self.replay and not T.keep_buffer_at_end)
        except Interrupted as e:
            interrupted(e, run, self.frames, (lambda: self.checkpoint(T.save_buffer)) if ready else None, bar,
                        self.collector)


@TRAINERS.register("evaluate", schema=EvaluateTrainerConfig)
def evaluate_policy(cfg, run: Run, resume_state: dict | None = None) -> dict:
    """``trainer=evaluate``: a non-learned policy (kind "evaluate") straight to the final evaluation."""
    from uwrl.build import make_algo, make_core, make_env

    algo = make_algo(cfg, make_env(cfg, 1, seed=cfg.seed))
    settings = make_core(cfg, 1, seed=cfg.seed).describe()
    return finish(cfg, run, algo.act_greedy, 0, settings, lambda: run.save({"algo": algo.state_dict(), "frames": 0}),
                  drop_buffer=False)
