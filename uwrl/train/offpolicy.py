"""The off-policy training loop (DQN and kin): TorchRL collector -> replay buffer -> updates,
periodic greedy evaluation on validation seeds, final evaluation on test seeds."""
from __future__ import annotations

import numpy as np

from uwrl.registry import TRAINERS
from uwrl.train.collectors import make_collector
from uwrl.train.loop import FrameTrainer, TrainerConfig
from uwrl.train.run import Run


class OffPolicyTrainer(FrameTrainer):
    """Collector batches (random actions for ``algo.learning_starts`` frames, or the policy's own
    with ``algo.warmup=policy``) into the replay buffer; ``algo.updates_per_frame`` gradient steps
    per frame collected."""

    def setup(self) -> None:
        super().setup()
        self.update_debt, self.losses = 0.0, []

    def collect(self):
        T, A = self.T, self.A
        remaining = T.total_frames - self.frames
        if remaining <= 0:
            return
        devices = getattr(self.algo, "collector_kwargs", {})     # a policy off the CPU: where it acts
        if devices and T.collector != "local":
            raise ValueError(f"device={self.cfg.device} acts in this process only (fix: trainer.collector=local, or device=cpu)")
        random_frames = max(0, A.learning_starts - self.frames) if getattr(A, "warmup", "random") == "random" else 0
        self.collector = make_collector(self.cfg, self.env, self.algo.policy, remaining, self.frames,
                                        init_random_frames=random_frames, **devices)
        for batch in self.collector:
            self.frames += batch.numel()
            self.track(batch, self.frames)
            yield batch

    def learn(self, batch) -> None:
        A = self.A
        self.algo.observe(batch.exclude("action_value", "chosen_action_value", "collector", "pose", ("next", "pose"),
                                       "domain", ("next", "domain")))
        if self.frames >= A.learning_starts:
            self.update_debt += batch.numel() * A.updates_per_frame
            while self.update_debt >= 1:
                self.losses.append(self.algo.update()["train/loss"])
                self.update_debt -= 1

    def row(self, seconds: float) -> dict:
        row = {"train/epsilon": self.algo.epsilon, **self.tracker.stats()}
        if self.losses:
            row["train/loss"] = float(np.mean(self.losses))
            self.losses.clear()
        return row


@TRAINERS.register("offpolicy", schema=TrainerConfig)
def train_offpolicy(cfg, run: Run, resume_state: dict | None = None) -> dict:
    return OffPolicyTrainer(cfg, run, resume_state)()
