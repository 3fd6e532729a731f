"""The on-policy training loop (A2C, PPO): the TorchRL collector steps ``num_envs`` environments
in parallel for ``frames_per_batch / num_envs`` steps, GAE turns the batch into advantages, the
algorithm takes ``epochs`` passes of minibatches over it, and the batch is dropped. A
curriculum (trainer.curriculum) changes the task's stage between batches; evaluation uses the
mean action on validation seeds, the final one on test seeds and the configured scenarios."""
from __future__ import annotations

import sys

import numpy as np
from tqdm import tqdm
from torchrl.envs.utils import ExplorationType

from uwrl.registry import TRAINERS
from uwrl.train.collectors import make_collector
from uwrl.train.curriculum import Curriculum, CurriculumConfig
from uwrl.train.loop import FrameTrainer, TrainerConfig
from uwrl.train.run import Run
from uwrl.checks import require
from dataclasses import dataclass, field


@dataclass
class OnPolicyTrainerConfig(TrainerConfig):
    """A2C/PPO: ``frames_per_batch / num_envs`` steps per env per batch, then the batch is spent."""
    total_frames: int = 2_000_000
    num_envs: int = 64
    frames_per_batch: int = 8192
    eval_every_frames: int = 200_000
    eval_episodes: int = 100
    checkpoint_every_frames: int = 500_000
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        # the curriculum sets the stage on this process's core; remote workers' cores would not follow
        require(self.collector_sync, "trainer.collector_sync=false: on-policy updates need every batch from the "
                "current weights (fix: trainer.collector_sync=true)")
        require(not self.curriculum.enabled or self.collector == "local",
                f"trainer.collector={self.collector} with trainer.curriculum.enabled=true: the curriculum changes the "
                f"stage of this process's env only (fix: trainer.collector=local, or trainer.curriculum.enabled=false)")


class OnPolicyTrainer(FrameTrainer):
    """Collector batches with exploration; the algorithm's ``learn`` spends each batch (GAE,
    ``epochs`` passes); the curriculum may change the task's stage after any batch."""

    log_points = 200
    replay = False

    def setup(self) -> None:
        super().setup()
        T = self.T
        self.rows: list[dict] = []
        self.curriculum = Curriculum.from_config(T.curriculum) if T.curriculum.enabled else None
        state = self.resume_state
        if self.curriculum is not None and state is not None and state.get("curriculum"):
            self.curriculum.load_state_dict(state["curriculum"])
        if self.curriculum is not None:
            self.curriculum.apply(self.core)
            self.settings["curriculum"] = f"{self.curriculum.num_stages} stages ({self.curriculum.mode}): " + \
                " ".join(f"{s.get('beta', '')}/{s.get('beta_max', '')}" for s in self.curriculum.stages)

    def policy(self):
        return self.algo.act_mean

    def collect(self):
        T = self.T
        remaining = T.total_frames - self.frames
        if remaining <= 0:
            return
        self.collector = make_collector(self.cfg, self.env, self.algo.policy, remaining, self.frames,
                                        exploration_type=ExplorationType.RANDOM)
        for batch in self.collector:
            self.frames += batch.numel()
            self.track(batch, self.frames)
            yield batch

    def learn(self, batch) -> None:
        A, n = self.A, batch.numel()
        batch = batch.exclude("collector", "pose", ("next", "pose"), "domain", ("next", "domain"))
        batch["next", "reward"] = batch["next", "reward"] * A.reward_scale
        if A.lr_schedule == "linear":
            self.algo.set_lr(A.lr * max(0.0, 1.0 - (self.frames - n) / self.T.total_frames))
        self.rows += self.algo.learn(batch)

    def stage_row(self) -> dict[str, float]:
        c = self.curriculum
        if c is None:
            return {}
        return {"train/stage": float(c.index),
                **{f"train/stage_{k}": float(v) for k, v in c.current.items() if isinstance(v, (int, float))}}

    def row(self, seconds: float) -> dict:
        """The mean of the updates since the last row."""
        row = {**{k: float(np.mean([r[k] for r in self.rows])) for k in self.rows[0]}, **self.tracker.stats(),
               **self.stage_row()}
        self.rows.clear()
        return row

    def after_batch(self, metrics: dict | None) -> None:
        c = self.curriculum
        if c is not None and c.update(self.frames, metrics):
            c.apply(self.core)
            self.run.log(self.frames, self.stage_row())
            tqdm.write(f"{self.cfg.exp_name}: curriculum stage {c.index + 1}/{c.num_stages} {c.current} "
                       f"at {self.frames} frames", file=sys.stderr)

    def extra_state(self) -> dict:
        return {"curriculum": self.curriculum.state_dict() if self.curriculum is not None else None}


@TRAINERS.register("onpolicy", schema=OnPolicyTrainerConfig)
def train_onpolicy(cfg, run: Run, resume_state: dict | None = None) -> dict:
    return OnPolicyTrainer(cfg, run, resume_state)()
