"""What every trainer's loop shares (:class:`Trainer`, the skeleton): the cadence of log rows,
validations and checkpoints, the progress bar, the end and the interrupt path; for trainers on
environment frames (:class:`FrameTrainer`) also training-episode bookkeeping, evaluation into
the run's recording and the final test evaluation. The trainers (offpolicy, onpolicy, distill,
perception) keep only what differs: where batches come from and how one becomes gradient steps."""
from __future__ import annotations

import collections
import sys
import time

import gymnasium as gym
import numpy as np

from tqdm import tqdm

from uwrl.train.episodes import EpisodeBuilder
from uwrl.train.evaluate import run_episodes
from uwrl.registry import TRAINERS
from uwrl.train.run import Interrupted, Run, print_table
from uwrl.checks import require
from dataclasses import dataclass, field
from typing import Any, Optional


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
    # where the training envs step (docs/scaling.md "Distributed collection"): local (in this
    # process), multiprocess (TorchRL worker processes) or ray (TorchRL's Ray collector)
    collector: str = "local"
    collector_workers: int = 1            # worker processes / Ray actors; num_envs is split evenly among them
    weight_sync_every: int = 1            # collector batches between pushes of the policy's weights to the workers
    collector_restarts: int = 3           # killed workers replaced per run before the run fails
    collector_address: str = ""           # collector=ray: an existing cluster (auto, host:port); empty: a local head
    # multiprocess: true = TorchRL's synchronous collector (workers wait while this process learns);
    # false = its asynchronous one (workers never wait; a batch may come from the previous weights)
    collector_sync: bool = True
    # a privileged planner (an algo name, e.g. quad_expert) whose action at every state the evaluation
    # visits is compared with the policy's: eval/reference_sq_error (uwrl.train.evaluate)
    reference: Optional[str] = None

    def __post_init__(self) -> None:
        require(self.collector in ("local", "multiprocess", "ray"),
                f"trainer.collector must be local, multiprocess or ray (got {self.collector})")
        require(self.collector_workers >= 1, f"trainer.collector_workers must be >= 1 (got {self.collector_workers})")
        require(self.collector != "local" or self.collector_workers == 1,
                f"trainer.collector_workers={self.collector_workers} needs workers: set trainer.collector=multiprocess or ray")
        require(self.num_envs % self.collector_workers == 0,
                f"trainer.num_envs ({self.num_envs}) must be a multiple of trainer.collector_workers "
                f"({self.collector_workers}): each worker steps num_envs/collector_workers envs")
        require(self.collector_sync or self.collector == "multiprocess",
                f"trainer.collector_sync=false needs worker processes (fix: trainer.collector=multiprocess, "
                f"got {self.collector})")
        require(self.weight_sync_every >= 1 and self.collector_restarts >= 0,
                "trainer.weight_sync_every must be >= 1 and trainer.collector_restarts >= 0")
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
    reference: Optional[str] = None       # as TrainerConfig.reference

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


class EpisodeTracker:
    """Returns/successes of finished training episodes, and env 0's episodes for recording."""

    def __init__(self, n: int, record_fraction: float, seed: int, obs_key: str, camera_frame=None,
                 obs_keys: list[str] | None = None, domain=None):
        """``camera_frame(obs row) -> image`` (the core's) when the task has a camera, else None;
        ``obs_keys``: the keys of a ``Dict`` observation (a row is then a dict, as in evaluation);
        ``domain``: the core's DomainSampler (``randomize=``), which decodes the ``domain`` rows the
        batches carry (from any collector), or None."""
        self.domain = domain
        self.obs_keys = list(obs_keys) if obs_keys else None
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
                o = self._row(batch, t)
                ep.state(batch["pose"][0, t].numpy(), frame=self.frame(o) if self.camera else None,
                         state=None if self.camera or isinstance(o, dict) else o)
                ep.step(batch["action"][0, t].tolist(), reward[0, t], done[0, t],
                        batch["action_value"][0, t].numpy() if has_q else None)
            if done[0, t]:
                draw = self.domain.decode(batch["domain"][0, t].numpy()) if self.domain is not None else None
                if ep is not None:
                    o = self._row(batch["next"], t)
                    ep.state(batch["next", "pose"][0, t].numpy(), frame=self.frame(o) if self.camera else None)
                    finished.append(ep.end(self.ret[0], self.success[0], **({"domain": draw} if draw else {})))
                self.current = self._new()
            self.ret[done[:, t]] = 0
            self.success[done[:, t]] = False
        return finished

    def _row(self, td, t: int):
        """Env 0's observation at step ``t``: an array, or a dict of them for a ``Dict`` observation."""
        if self.obs_keys:
            return {k: td[k][0, t].numpy() for k in self.obs_keys}
        return td[self.obs_key][0, t].numpy()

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
    if resume_state is None:
        from uwrl.algos.init_from import init_from

        init_from(cfg, algo, run.dir)          # algo.init_from: another run's trained network
    else:
        algo.load_state_dict(resume_state["algo"])
        frames = int(resume_state["frames"])
        run.restore(resume_state)
        env.core.rng.bit_generator.state = resume_state["env_rng"]
        if resume_state.get("env_stream") is not None:     # the next scenes and domain draws (stream_state)
            env.core.load_stream_state(resume_state["env_stream"])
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


class Trainer:
    """The skeleton of every trainer: ``setup`` (restored when resuming), then for each batch that
    ``collect`` yields: ``learn`` from it, a log row every ``log_every`` units of progress, a
    validation every ``eval_every``, a checkpoint every ``ckpt_every`` (``cadence``); at the end
    ``finish`` (the test evaluation, the last checkpoint, metrics.json and the table); on
    SIGINT/SIGTERM a checkpoint and the one-line resume hint. Progress counts environment frames
    (:class:`FrameTrainer`) or gradient steps (``trainer=perception``); the run's curves are
    logged against ``frames_seen``.

    A trainer is the part that differs: where batches come from, how one becomes gradient steps,
    what its rows, its validation and its end are."""

    unit = "fr"                      # the progress bar's unit
    at_end = False                   # also log a row and validate after the last batch
    validation_key = "eval/success_rate"   # the validation figure the bar shows

    def __init__(self, cfg, run: Run, resume_state: dict | None):
        self.cfg, self.run, self.resume_state = cfg, run, resume_state
        self.T = cfg.trainer
        self.collector = None

    # -- what a trainer defines ------------------------------------------------------------------
    def setup(self) -> None:
        raise NotImplementedError

    @property
    def progress(self) -> int:
        raise NotImplementedError

    @property
    def total(self) -> int:
        raise NotImplementedError

    @property
    def frames_seen(self) -> int:
        return self.progress

    def cadence(self) -> tuple[int, int, int]:
        """``(log_every, eval_every, ckpt_every)`` in units of progress."""
        raise NotImplementedError

    def collect(self):
        """Yield batches; ``progress`` counts them once ``learn`` has run."""
        raise NotImplementedError

    def learn(self, batch) -> None:
        raise NotImplementedError

    def log_row(self, seconds: float, advanced: int) -> dict:
        """A log row (``advanced`` units of progress in ``seconds`` since the last)."""
        return {}

    def validate(self) -> dict:
        raise NotImplementedError

    def after_batch(self, metrics: dict | None) -> None:
        """After each batch; ``metrics`` the validation's when one ran."""

    def periodic_checkpoint(self) -> None:
        raise NotImplementedError

    def finish(self) -> dict:
        raise NotImplementedError

    def postfix(self, row: dict) -> dict:
        """What the bar shows after a log row."""
        return {}

    # -- the loop --------------------------------------------------------------------------------
    def __call__(self) -> dict:
        run = self.run
        ready, bar = False, None
        try:
            self.setup()
            ready = True
            log_every, eval_every, ckpt_every = self.cadence()
            p = self.progress
            next_log, next_eval, next_ckpt = ((p // k + 1) * k for k in (log_every, eval_every, ckpt_every))
            key = self.validation_key
            self.last_eval = next((r[key] for r in reversed(run.history) if key in r), float("nan"))
            bar = tqdm(total=self.total, initial=p, unit=self.unit, dynamic_ncols=True, disable=not self.cfg.logger.progress,
                       desc=self.cfg.exp_name, file=sys.stderr, mininterval=1.0 if sys.stderr.isatty() else 30.0)
            t_row, p_row, learn_s, aside_s = time.perf_counter(), p, 0.0, 0.0
            for batch in self.collect():
                t_learn = time.perf_counter()
                self.learn(batch)
                learn_s += time.perf_counter() - t_learn
                p = self.progress
                end = self.at_end and p >= self.total
                if p >= next_log or end:
                    now = time.perf_counter()
                    # what bounds the rate: the learner's share of the training wall since the last
                    # row (validation and checkpoints aside; the rest is collection: env steps,
                    # rendering, labelling, the policy's actions)
                    train_s = max(now - t_row - aside_s, 1e-9)
                    row = self.log_row(now - t_row, p - p_row) | {"time/learn_fraction": learn_s / train_s}
                    t_row, p_row, learn_s, aside_s = now, p, 0.0, 0.0
                    run.log(self.frames_seen, row)
                    next_log += log_every
                    bar.set_postfix(**self.postfix(row), refresh=False)
                metrics, t_aside = None, time.perf_counter()
                if p >= next_eval or end:
                    metrics = self.validate()
                    run.log(self.frames_seen, metrics)
                    self.last_eval = metrics.get(key, self.last_eval)
                    next_eval += eval_every
                    bar.set_postfix(**self.postfix({}), refresh=False)
                self.after_batch(metrics)
                if p >= next_ckpt:
                    self.periodic_checkpoint()
                    next_ckpt += ckpt_every
                aside_s += time.perf_counter() - t_aside
                bar.update(p - bar.n)
            if self.collector is not None:
                self.collector.shutdown()
                self.collector = None
            bar.close()
            return self.finish()
        except Interrupted as e:
            interrupted(e, run, self.frames_seen, self.periodic_checkpoint if ready else None, bar, self.collector)


class FrameTrainer(Trainer):
    """A trainer on environment frames: build the env and the algorithm (restored when resuming),
    validate the greedy policy on validation seeds, finish with the test seeds and every
    configured scenario. Its subclasses define ``collect`` (a TorchRL collector, or the core
    stepped directly), ``learn`` and ``row`` (what their log rows add)."""

    log_points = 100                 # log rows over the run
    replay = True                    # the algorithm keeps a replay buffer (checkpointed, restored)

    def __init__(self, cfg, run: Run, resume_state: dict | None):
        super().__init__(cfg, run, resume_state)
        self.A = cfg.algo
        self.frames = 0

    # -- what a frame trainer defines ------------------------------------------------------------
    def row(self, seconds: float) -> dict:
        """What the trainer adds to a log row (``seconds`` since the last row)."""
        return {}

    def policy(self):
        """The action function evaluated (greedy by default)."""
        return self.algo.act_greedy

    def extra_state(self) -> dict:
        return {}

    # -- the skeleton's hooks --------------------------------------------------------------------
    @property
    def progress(self) -> int:
        return self.frames

    @property
    def total(self) -> int:
        return self.T.total_frames

    def cadence(self) -> tuple[int, int, int]:
        T = self.T
        return max(T.frames_per_batch, T.total_frames // self.log_points), T.eval_every_frames, T.checkpoint_every_frames

    def setup(self) -> None:
        self.env, self.algo, self.frames = build(self.cfg, self.run, self.resume_state)
        self.core = self.env.core
        if self.replay:
            restore_replay(self.run, self.algo, self.resume_state)
        self.camera_topic, self.pose_topics = self.core.camera_topic, self.core.pose_topics
        space = self.core.observation_space
        self.tracker = EpisodeTracker(self.T.num_envs, self.cfg.logger.train_episode_fraction, self.cfg.seed,
                                      self.env.obs_key, self.core.camera_frame if self.camera_topic else None,
                                      obs_keys=list(space.spaces) if isinstance(space, gym.spaces.Dict) else None,
                                      domain=getattr(self.core, "domain", None))
        self.settings = self.core.describe()     # the configured task (evaluations use it)

    def log_row(self, seconds: float, advanced: int) -> dict:
        self._fps = advanced / max(seconds, 1e-9)
        return {"train/fps": self._fps, **self.row(seconds)}

    def postfix(self, row: dict) -> dict:
        return ({"fps": f"{self._fps:.0f}"} if row else {}) | {"eval_success": f"{self.last_eval:.2f}"}

    def validate(self) -> dict:
        return evaluate_into(self.cfg, self.run, self.policy(), "val", self.T.eval_episodes, self.frames)

    def track(self, batch, frames: int) -> None:
        """Training episodes of env 0 into the recording (``frames``: the count they end at)."""
        for ep in self.tracker.add(batch):
            self.run.record_episode("train", ep, frames, self.camera_topic, self.pose_topics)

    def checkpoint(self, with_buffer: bool = True) -> None:
        stream = getattr(self.core, "stream_state", None)
        state = {"algo": self.algo.state_dict(), "frames": self.frames, "env_rng": self.core.rng.bit_generator.state,
                 "env_stream": stream() if stream else None, **self.extra_state()}
        self.run.save(state, self.algo.buffer if with_buffer and self.replay else None)

    def periodic_checkpoint(self) -> None:
        self.checkpoint(self.T.save_buffer)

    def finish(self) -> dict:
        return finish(self.cfg, self.run, self.policy(), self.frames, self.settings,
                      lambda: self.checkpoint(with_buffer=False), drop_buffer=self.replay and not self.T.keep_buffer_at_end)


@TRAINERS.register("evaluate", schema=EvaluateTrainerConfig)
def evaluate_policy(cfg, run: Run, resume_state: dict | None = None) -> dict:
    """``trainer=evaluate``: a non-learned policy (kind "evaluate") straight to the final evaluation."""
    from uwrl.build import make_algo, make_env

    env = make_env(cfg, 1, seed=cfg.seed)
    algo = make_algo(cfg, env)
    settings = env.core.describe()
    return finish(cfg, run, algo.act_greedy, 0, settings, lambda: run.save({"algo": algo.state_dict(), "frames": 0}),
                  drop_buffer=False)
