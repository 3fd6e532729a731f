"""A third backend is new files: a sim, a task, an algorithm, a network and a perception model
declared in a module outside uwrl (with their YAML beside it), trained by ``make train``'s entry
point. Nothing in uwrl/ is edited; the walk-through is docs/extending.md."""
import json
import os
import subprocess
import sys
import textwrap

from conftest import assert_clean_failure
from uwrl.paths import CONF_DIR

PLUGIN = '''
"""A point on a line that must reach a marked target: the smallest camera task."""
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from uwrl.algos.dqn import DQN, DQNConfig
from uwrl.perception.models import PerceptionNet, perception_model
from uwrl.registry import ALGOS, NETWORKS, SIMS, TASKS


@dataclass
class LineSettings:
    length: float = 1.0          # m
    pixels: int = 16             # the camera's image is pixels x pixels


@SIMS.register("toy_line", schema=LineSettings)
def make_line(cfg):
    return cfg                   # the backend is its geometry


@dataclass
class ReachSettings:
    max_steps: int = 20
    step: float = 0.125          # m per action
    success_radius: float = 0.07 # m


class ReachBatch:
    camera_topic = "/toy/camera"
    pose_size = 3

    def __init__(self, s, line, n, seed):
        if not isinstance(line, LineSettings):
            raise ValueError("task=toy_reach runs on sim=toy_line (fix: sim=toy_line)")
        self.s, self.line, self.n = s, line, n
        p = line.pixels
        self.observation_space = gym.spaces.Dict({"rgb": gym.spaces.Box(0, 255, (p, p, 3), np.uint8)})
        self.action_space = gym.spaces.Discrete(2)          # left, right
        self.x, self.goal, self.t = np.zeros(n), np.zeros(n), np.zeros(n, np.int64)
        self.seed(seed)

    def seed(self, seed):
        self.rng = np.random.default_rng(seed)

    def _obs(self):
        p = self.line.pixels
        img = np.zeros((self.n, p, p, 3), np.uint8)
        col = lambda v: np.clip((v / self.line.length * (p - 1)).round().astype(int), 0, p - 1)  # noqa: E731
        img[np.arange(self.n), :, col(self.x), 0] = 255
        img[np.arange(self.n), :, col(self.goal), 1] = 255
        return {"rgb": img}

    def reset(self, mask=None):
        idx = np.arange(self.n) if mask is None else np.flatnonzero(mask)
        self.x[idx] = self.rng.uniform(0, self.line.length, idx.size)
        self.goal[idx] = self.rng.uniform(0, self.line.length, idx.size)
        self.t[idx] = 0
        return self._obs()

    def step(self, action):
        before = np.abs(self.x - self.goal)
        self.x = np.clip(self.x + np.where(np.asarray(action) == 1, 1, -1) * self.s.step, 0, self.line.length)
        self.t += 1
        dist = np.abs(self.x - self.goal)
        success = dist < self.s.success_radius
        trunc = (self.t >= self.s.max_steps) & ~success
        info = {"success": success, "distance": dist, "pose": self.pose_vector()}
        return self._obs(), (before - dist) / self.s.step, success, trunc, info

    def camera_frame(self, row):
        return row["rgb"]

    def pose_vector(self):
        return np.stack([self.x, self.goal, np.zeros(self.n)], 1).astype(np.float32)

    @staticmethod
    def pose_topics(pose):
        return {"/toy/point": np.asarray(pose)[None, :3]}

    def describe(self):
        return asdict(self.s)


@TASKS.register("toy_reach", schema=ReachSettings)
def make_reach(task_cfg, sim, num_envs, seed, threads=1):
    return ReachBatch(ReachSettings(**{k: getattr(task_cfg, k) for k in ReachSettings.__dataclass_fields__}), sim, num_envs, seed)


class ColumnTorso(nn.Module):
    """Mean over the rows of a (1, H, W) map, then a small MLP: the line is one-dimensional."""

    def __init__(self, in_shape, hidden=32):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_shape[-1], hidden), nn.ReLU())
        self.out_dim = hidden

    def forward(self, x):
        return self.net(x.mean(-2).flatten(1))


NETWORKS.register("toy_columns")(ColumnTorso)


@dataclass
class ColumnDQNConfig(DQNConfig):
    network: str = "toy_columns"
    obs_key: str = "depth"       # what the perception model writes


@ALGOS.register("toy_dqn", schema=ColumnDQNConfig, trainer="offpolicy")
class ColumnDQN(DQN):
    """DQN on the perception map."""


@dataclass
class BrightnessSettings:
    lr: float = 1e-3


@perception_model("toy_brightness", BrightnessSettings)
class Brightness(PerceptionNet):
    """A 1x1 convolution: 'depth' as a positive function of the colour."""

    def __init__(self, settings=None):
        super().__init__(settings)
        self.conv = nn.Conv2d(3, 1, 1)

    def predict(self, rgb01, **_):
        return nn.functional.softplus(self.conv(rgb01))
'''

YAML = {
    "sim/toy_line.yaml": "defaults:\n  - /schema/sim/toy_line@_here_\n  - _self_\n",
    "task/toy_reach.yaml": "defaults:\n  - /schema/task/toy_reach@_here_\n  - _self_\n",
    "algo/toy_dqn.yaml": "defaults:\n  - /schema/algo/toy_dqn@_here_\n  - _self_\n",
    "perception/toy_brightness.yaml": "defaults:\n  - /schema/perception/toy_brightness@_here_\n  - _self_\n",
    "exp/toy_reach_dqn.yaml": textwrap.dedent("""\
        # @package _global_
        defaults:
          - override /sim: toy_line
          - override /task: toy_reach
          - override /perception: toy_brightness
          - override /algo: toy_dqn
        task:
          max_steps: 20
        algo:
          learning_starts: 64
          buffer_size: 1000
          eps_frames: 256
          bf16: false
          channels_last: false
        """),
}


def _write_plugin(root):
    (root / "toyworld.py").write_text(PLUGIN)
    for rel, text in YAML.items():
        (root / "conf" / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / "conf" / rel).write_text(text)


def _train(root, *args):
    env = {**os.environ, "OMP_NUM_THREADS": "1", "UWRL_PLUGINS": "toyworld",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "uwrl.cli.train", *args], cwd=CONF_DIR.parent, env=env,
                          capture_output=True, text=True, timeout=300)


def test_a_toy_backend_of_new_files_trains_through_make_train(tmp_path):
    _write_plugin(tmp_path)
    ckpt = tmp_path / "toy_brightness.pt"
    saver = ("import sys; sys.path.insert(0, sys.argv[1]); import toyworld; "
             "from uwrl.perception.checkpoint import save_checkpoint; "
             "save_checkpoint(sys.argv[2], toyworld.Brightness())")
    subprocess.run([sys.executable, "-c", saver, str(tmp_path), str(ckpt)], check=True, timeout=120)
    run = tmp_path / "run"
    proc = _train(tmp_path, "exp=toy_reach_dqn", f"perception.checkpoint={ckpt}", "trainer.total_frames=512",
                  "trainer.num_envs=4", "trainer.frames_per_batch=32", "trainer.eval_every_frames=256",
                  "trainer.eval_episodes=4", "trainer.final_eval_episodes=8", "trainer.checkpoint_every_frames=256",
                  "logger.train_episode_fraction=1.0",
                  "logger.progress=false", "threads=1", f"hydra.run.dir={run}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((run / "metrics.json").read_text())
    assert 0.0 <= metrics["eval/success_rate"] <= 1.0 and metrics["task"]["max_steps"] == 20
    losses = [r["train/loss"] for r in json.loads((run / "history.json").read_text()) if "train/loss" in r]
    assert losses and all(v == v for v in losses)                        # it learned (finite losses)
    cfg = (run / "config.yaml").read_text()
    assert "exp_name: toy_reach_dqn" in cfg and "name: offpolicy" in cfg   # named and trained by its declarations
    assert (run / "run.mcap").is_file() and (run / "checkpoints" / "last.pt").is_file()


def test_a_toy_task_on_the_wrong_sim_fails_in_one_line(tmp_path):
    _write_plugin(tmp_path)
    proc = _train(tmp_path, "exp=toy_reach_dqn", "sim=arm2d", "perception=none", "algo.obs_key=rgb",
                  "trainer.total_frames=64", "logger.progress=false", "threads=1", f"hydra.run.dir={tmp_path}/run")
    assert_clean_failure(proc, "task=toy_reach runs on sim=toy_line")
