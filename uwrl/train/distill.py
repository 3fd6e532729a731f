"""The distillation loop (``trainer=distill``, e.g. ``algo=dagger``): the batched task core is
stepped directly (``num_envs`` episodes; no collector: the expert reads the core's true state
each step), every visited observation is labelled by the expert, the env runs the expert's
action with probability beta (annealed by the algorithm) and the student's greedy action
otherwise, and the student learns by supervised minibatch steps at ``algo.updates_per_frame``.
Periodic greedy evaluation on validation seeds, checkpoints, the final test evaluation and the
table are the shared loop's (uwrl.train.loop)."""
from __future__ import annotations

import time

import numpy as np
import torch
from tensordict import TensorDict

from uwrl.registry import TRAINERS
from uwrl.train.loop import FrameTrainer, TrainerConfig
from uwrl.train.run import Run
from dataclasses import dataclass


@dataclass
class DistillTrainerConfig(TrainerConfig):
    """``trainer=distill``: the batched task core stepped directly, every visited observation
    labelled by the expert; ``frames_per_batch`` frames between learner phases."""
    total_frames: int = 300_000
    num_envs: int = 64
    frames_per_batch: int = 64
    eval_every_frames: int = 50_000
    eval_episodes: int = 100
    checkpoint_every_frames: int = 100_000


def _step_batch(obs_key, obs, action, nxt, reward, done, success, pose, next_pose, domain=None) -> TensorDict:
    """One step of every env as the [envs, 1] batch the episode tracker reads (views, no copies);
    ``domain``: the episodes' draws as rows (randomize=, DomainSampler.encode), or None."""
    n = len(reward)
    col = lambda a: torch.as_tensor(np.asarray(a)).reshape(n, 1, 1)  # noqa: E731
    td = TensorDict({
        obs_key: torch.from_numpy(obs)[:, None], "action": torch.as_tensor(action)[:, None],
        "pose": torch.as_tensor(pose)[:, None],
        "next": {obs_key: torch.from_numpy(nxt)[:, None], "reward": col(reward), "done": col(done),
                 "success": col(success), "pose": torch.as_tensor(next_pose)[:, None]},
    }, batch_size=[n, 1])
    if domain is not None:
        td["domain"] = torch.from_numpy(domain)[:, None]
    return td


class DistillTrainer(FrameTrainer):
    """The core stepped directly; each step labelled by the expert, the expert's action taken with
    probability beta; supervised steps at ``algo.updates_per_frame`` after each batch."""

    def setup(self) -> None:
        super().setup()
        self.algo.attach_expert(self.core)
        self.update_debt, self.rows, self.agree, self.expert_share, self.label_s = 0.0, [], [], [], 0.0

    def collect(self):
        core, algo, T, n = self.core, self.algo, self.T, self.core.n
        obs = core.reset()
        pose = core.pose_vector()
        while self.frames < T.total_frames:
            for _ in range(T.frames_per_batch // n):
                t0 = time.perf_counter()
                labels = algo.labels(core)
                self.label_s += time.perf_counter() - t0
                student = algo.act_greedy(torch.from_numpy(obs))[0].numpy()
                use_expert = algo.rng.random(n) < algo.beta(self.frames)
                action = np.where(use_expert.reshape(-1, *([1] * (student.ndim - 1))),
                                  algo.expert_action(labels, core), student)
                if algo.discrete:
                    action = action.astype(np.int64)
                    self.agree.append(float(algo.optimal(labels)[np.arange(n), student].mean()))
                self.expert_share.append(float(use_expert.mean()))
                algo.observe(obs, labels)
                nxt, reward, term, trunc, info = core.step(action)
                done = term | trunc
                domain = getattr(core, "domain", None)
                self.track(_step_batch(self.env.obs_key, obs, action, nxt, reward, done, info["success"], pose,
                                       info["pose"], domain.encode(core.domain_draws) if domain else None),
                           self.frames + n)
                obs = core.reset(done) if done.any() else nxt
                pose = core.pose_vector() if done.any() else info["pose"]
                self.frames += n
            yield None

    def learn(self, batch) -> None:
        if self.frames >= self.A.learning_starts:
            self.update_debt += self.T.frames_per_batch * self.A.updates_per_frame
            while self.update_debt >= 1:
                self.rows.append(self.algo.update(self.frames))
                self.update_debt -= 1

    def row(self, seconds: float) -> dict:
        algo = self.algo
        row = {"train/beta": algo.beta(self.frames), "train/expert_share": float(np.mean(self.expert_share)),
               "train/label_seconds_share": self.label_s / max(seconds, 1e-9), **self.tracker.stats()}
        if self.agree:       # on-policy: the student's greedy choice inside the expert's set
            row["train/agreement"] = float(np.mean(self.agree))
        if self.rows:
            row.update({k: float(np.mean([r[k] for r in self.rows])) for k in self.rows[0]})
        self.rows.clear(), self.agree.clear(), self.expert_share.clear()
        self.label_s = 0.0
        return row


@TRAINERS.register("distill", schema=DistillTrainerConfig)
def train_distill(cfg, run: Run, resume_state: dict | None = None) -> dict:
    return DistillTrainer(cfg, run, resume_state)()
