import os
import warnings

import pytest

os.environ.setdefault("RL_WARNINGS", "False")
warnings.filterwarnings("ignore")

# A budget small enough to smoke-run any experiment in seconds.
TINY = ["trainer.total_frames=256", "trainer.num_envs=4", "trainer.frames_per_batch=32",
        "trainer.eval_every_frames=128",
        "trainer.eval_episodes=3", "trainer.final_eval_episodes=4", "trainer.checkpoint_every_frames=128",
        "logger.progress=false", "threads=1"]
# and per algorithm (keys only some algorithms have); non-learned policies only evaluate
TINY_ALGO = {"dqn": ["algo.learning_starts=64", "algo.buffer_size=1000"], "ppo": ["algo.minibatch_size=16"],
             "a2c": [], "policy_search": [], "random": [], "constant": []}
TINY_EVALUATE = ["trainer.final_eval_episodes=4", "logger.progress=false", "threads=1"]


def compose_cfg(overrides=()):
    from hydra import compose, initialize_config_dir

    from uwrl.cli.common import CONF_DIR
    import uwrl.config  # noqa: F401  (registers the schemas)

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.fixture
def train_tiny(tmp_path):
    """Run one experiment in-process with the tiny budget; returns (final metrics, run dir)."""
    from uwrl.cli.train import run_experiment

    def go(exp="quickstart", extra=(), run_dir=None):
        base = compose_cfg([f"exp={exp}", *extra])
        tiny = TINY_EVALUATE if base.trainer.name == "evaluate" else TINY
        overrides = [f"exp={exp}", *tiny, *TINY_ALGO[base.algo.name], *extra]
        cfg = compose_cfg(overrides)
        d = run_dir or tmp_path / f"{exp}-{len(list(tmp_path.iterdir()))}"
        d.mkdir(parents=True, exist_ok=True)
        return run_experiment(cfg, d, multirun=False, overrides=overrides), d

    return go
