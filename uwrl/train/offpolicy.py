"""The off-policy training loop (DQN and kin): TorchRL collector -> replay buffer -> updates,
periodic greedy evaluation on validation seeds, final evaluation on test seeds."""
from __future__ import annotations

import collections
import sys
import time

import numpy as np
import torch
from tqdm import tqdm
from torchrl.collectors import Collector

from uwrl.build import make_algo, make_env
from uwrl.train.evaluate import run_episodes
from uwrl.train.run import Interrupted, Run, print_table


class EpisodeTracker:
    """Returns/successes of finished training episodes, and env 0's episodes for recording."""

    def __init__(self, n: int, record_fraction: float, seed: int):
        self.ret = np.zeros(n)
        self.success = np.zeros(n, bool)
        self.recent = collections.deque(maxlen=100)
        self.fraction = record_fraction
        self.rng = np.random.default_rng(seed + 7919)
        self.current = self._new()

    def _new(self):
        return {"frames": [], "pose": [], "action": [], "reward": [], "done": [], "q": []} \
            if self.rng.random() < self.fraction else None

    def add(self, batch) -> list[dict]:
        """Consume a collected batch [envs, T]; returns env 0's finished recorded episodes."""
        reward = batch["next", "reward"][..., 0].numpy()
        done = batch["next", "done"][..., 0].numpy()
        succ = batch["next", "success"][..., 0].numpy()
        finished = []
        for t in range(reward.shape[1]):
            self.ret += reward[:, t]
            self.success |= succ[:, t]
            for i in np.flatnonzero(done[:, t]):
                self.recent.append((self.ret[i], self.success[i]))
            ep = self.current
            if ep is not None:
                ep["frames"].append(batch["pixels"][0, t, -1].numpy())
                ep["pose"].append(batch["pose"][0, t].numpy())
                ep["action"].append(int(batch["action"][0, t]))
                ep["reward"].append(float(reward[0, t]))
                ep["done"].append(bool(done[0, t]))
                ep["q"].append(batch["action_value"][0, t].numpy() if "action_value" in batch.keys() else None)
            if done[0, t]:
                if ep is not None:
                    ep["frames"].append(batch["next", "pixels"][0, t, -1].numpy())
                    ep["pose"].append(batch["next", "pose"][0, t].numpy())
                    ep.update(ret=float(self.ret[0]), success=bool(self.success[0]))
                    finished.append(ep)
                self.current = self._new()
            self.ret[done[:, t]] = 0
            self.success[done[:, t]] = False
        return finished

    def stats(self) -> dict[str, float]:
        if not self.recent:
            return {}
        r = np.array(self.recent, dtype=float)
        return {"train/episode_return": float(r[:, 0].mean()), "train/success_rate": float(r[:, 1].mean())}


def train_offpolicy(cfg, run: Run, resume_state: dict | None = None) -> dict:
    T, A = cfg.trainer, cfg.algo
    collector, frames = None, 0
    try:
        env = make_env(cfg, T.num_envs, seed=cfg.seed)
        algo = make_algo(cfg, env)
        core = env.core
        if resume_state is not None:
            algo.load_state_dict(resume_state["algo"])
            frames = int(resume_state["frames"])
            run.restore(resume_state)
            core.rng.bit_generator.state = resume_state["env_rng"]
            bdir = run.ckpt_dir / "buffer"
            if bdir.is_dir():
                algo.buffer.loads(bdir)
            else:
                print(f"uwrl: {bdir} missing (the run had finished); resuming with an empty replay buffer", file=sys.stderr)
        tracker = EpisodeTracker(T.num_envs, cfg.logger.train_episode_fraction, cfg.seed)
        camera_topic, pose_topics = core.camera_topic, core.pose_topics
        settings = core.describe()

        def evaluate(split: str, n: int) -> dict[str, float]:
            keep = n if cfg.logger.eval_episodes_per_eval < 0 else min(n, cfg.logger.eval_episodes_per_eval)
            out = run_episodes(cfg, algo.act_greedy, n, split, keep=keep)
            for ep in out["episodes"]:
                if not run.record_episode("eval", ep, frames, out["camera_topic"], out["pose_topics"]):
                    break
            return {f"eval/{k}": v for k, v in out["metrics"].items()}

        def checkpoint(with_buffer: bool = True):
            run.save({"algo": algo.state_dict(), "frames": frames, "env_rng": core.rng.bit_generator.state},
                     algo.buffer if with_buffer else None)

        remaining = T.total_frames - frames
        next_eval = (frames // T.eval_every_frames + 1) * T.eval_every_frames
        next_ckpt = (frames // T.checkpoint_every_frames + 1) * T.checkpoint_every_frames
        log_every = max(T.frames_per_batch, T.total_frames // 100)
        next_log = (frames // log_every + 1) * log_every
        last_eval = next((r["eval/success_rate"] for r in reversed(run.history) if "eval/success_rate" in r), float("nan"))
        update_debt, losses = 0.0, []
        bar = tqdm(total=T.total_frames, initial=frames, unit="fr", dynamic_ncols=True, disable=not cfg.logger.progress,
                   desc=cfg.exp_name, file=sys.stderr, mininterval=1.0 if sys.stderr.isatty() else 30.0)
        t_fps, f_fps = time.perf_counter(), frames
        if remaining > 0:
            collector = Collector(env, algo.policy, frames_per_batch=T.frames_per_batch, total_frames=remaining,
                                  init_random_frames=max(0, A.learning_starts - frames))
            for batch in collector:
                n = batch.numel()
                frames += n
                for ep in tracker.add(batch):
                    run.record_episode("train", ep, frames, camera_topic, pose_topics)
                algo.observe(batch.exclude("action_value", "chosen_action_value", "collector", "pose", ("next", "pose")))
                if frames >= A.learning_starts:
                    update_debt += n * A.updates_per_frame
                    while update_debt >= 1:
                        losses.append(algo.update()["train/loss"])
                        update_debt -= 1
                if frames >= next_log:
                    now = time.perf_counter()
                    fps = (frames - f_fps) / max(now - t_fps, 1e-9)
                    t_fps, f_fps = now, frames
                    row = {"train/fps": fps, "train/epsilon": algo.epsilon, **tracker.stats()}
                    if losses:
                        row["train/loss"] = float(np.mean(losses))
                        losses.clear()
                    run.log(frames, row)
                    next_log += log_every
                    bar.set_postfix(fps=f"{fps:.0f}", eps=f"{algo.epsilon:.2f}", eval_success=f"{last_eval:.2f}", refresh=False)
                if frames >= next_eval:
                    m = evaluate("val", T.eval_episodes)
                    run.log(frames, m)
                    last_eval = m["eval/success_rate"]
                    next_eval += T.eval_every_frames
                    bar.set_postfix(eps=f"{algo.epsilon:.2f}", eval_success=f"{last_eval:.2f}", refresh=False)
                if frames >= next_ckpt:
                    checkpoint(T.save_buffer)
                    next_ckpt += T.checkpoint_every_frames
                bar.update(n)
            collector.shutdown()
            collector = None
        bar.close()
        final = evaluate("test", T.final_eval_episodes)
        checkpoint(with_buffer=False)      # after the test episodes, so their ids are not reused
        if not T.keep_buffer_at_end:
            run.drop_buffer()
        final.update({"eval/split": "test", "eval/episodes": T.final_eval_episodes})
        run.log(frames, {k.replace("eval/", "test/"): v for k, v in final.items() if isinstance(v, float)}, curve=False)
        run.finish(final, settings)
        print_table(f"{cfg.exp_name}: final greedy evaluation ({T.final_eval_episodes} test episodes, "
                    f"{frames} frames, {run.wall / 60:.1f} min)", final, settings)
        print(f"run directory: {run.dir}")
        return final
    except Interrupted as e:
        if "bar" in locals():
            bar.close()
        if collector is not None:
            collector.shutdown()
        if "algo" not in locals():
            run.close()
            print(f"uwrl: {e} during set-up; nothing to checkpoint yet", file=sys.stderr)
            raise SystemExit(128 + e.signum)
        checkpoint(T.save_buffer)
        run.close()
        print(f"uwrl: {e} at {frames} frames; checkpoint saved, recording closed. "
              f"Continue with: make train ARGS=\"resume={run.dir}\"", file=sys.stderr)
        raise SystemExit(128 + e.signum)
