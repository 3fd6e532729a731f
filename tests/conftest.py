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
# (fp32 in the smoke runs: bf16 matmuls are ~4x slower on CPUs without bf16 units;
# tests/test_train.py trains the bf16 + channels-last path once)
TINY_ALGO = {"dqn": ["algo.learning_starts=64", "algo.buffer_size=1000", "algo.bf16=false", "algo.channels_last=false"], "ppo": ["algo.minibatch_size=16"],
             "a2c": [], "policy_search": [], "random": [], "constant": [], "perception": [],
             "transmission_escape": [], "obstacle_planner": [], "arm_planner": [], "quad_expert": [], "quad_depth_planner": [], "wpnet": [],
             "dagger": ["algo.learning_starts=32", "algo.buffer_size=1000", "algo.beta_frames=128",
                        "trainer.eval_every_frames=64"]}
# a DAgger student's expert, by its name: one sweep round of the arm's credit field; the obstacle
# wavefront on a 0.5 m grid (25x fewer cells than the 0.1 m default: ~0.05 s a scene, not ~1 s)
TINY_EXPERT = {"arm_planner": ["+algo.expert_settings.rounds=1"], "obstacle_planner": ["+algo.expert_settings.cell=0.5"]}
# the closed-loop obstacle task: a 128x96 camera (CtrlNet's four convolutions need 96 rows), 12 steps,
# a sparse field (drawing and loading 90 obstacles per episode is most of a tiny run's time)
TINY_OBSTACLE = ["sim.camera.width=128", "sim.camera.height=96", "task.max_steps=12", "sim.scene.density=1"]
# the quadrotor tasks: a 6 m forest without textures (an expert crosses it in ~5 s), 6 s
TINY_QUAD = ["sim.scene.length=6", "sim.scene.texture=false", "task.time_limit=6"]


def tiny_perception_checkpoint(name: str, directory) -> str:
    """An untrained model saved as a checkpoint at the tiny obstacle camera's size (tests only:
    the experiments need trained ones)."""
    import torch

    from uwrl.perception.checkpoint import save_checkpoint
    from uwrl.perception.models import MODELS

    torch.manual_seed(0)        # the same weights whichever tests ran before in this process
    cls = MODELS[name]
    fields = {f for f in cls.settings_cls.__dataclass_fields__}
    settings = cls.settings_cls(**({"height": 96, "width": 128} if "height" in fields else {}))
    kw = {"scale_factor": 2.5} if cls.monocular else {}
    if cls.camera_keys:
        kw["camera"] = {"fx_over_width": 0.6, "baseline": 0.12}
    return str(save_checkpoint(f"{directory}/{name}.pt", cls(settings), **kw))


def tiny_init_source(text: str, directory, tiny: list[str]) -> str:
    """``algo.init_from``'s source as a finished run at the tiny budget's sizes: ``latest:<exp>``'s
    algorithm built, untrained, and saved as make train leaves a run (tests only: the experiments
    start from trained runs under outputs/)."""
    from pathlib import Path

    import torch
    from omegaconf import OmegaConf

    from uwrl.build import make_algo, make_env
    from uwrl.jsonio import dump_json

    exp = str(text).partition("latest:")[2] or str(text)
    src = compose_cfg([f"exp={exp}"])
    expert = TINY_EXPERT[src.algo.expert] if src.algo.name == "dagger" else []
    cfg = compose_cfg([f"exp={exp}", *tiny, *TINY_ALGO[src.algo.name], *expert])
    torch.manual_seed(0)        # the same weights whichever tests ran before in this process
    algo = make_algo(cfg, make_env(cfg, 1, seed=0))
    run = Path(directory) / "init_from" / exp
    (run / "checkpoints").mkdir(parents=True, exist_ok=True)
    (run / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    torch.save({"algo": algo.state_dict(), "frames": 0}, run / "checkpoints" / "last.pt")
    dump_json(run / "metrics.json", {"frames": 0})
    return str(run)


TINY_EVALUATE = ["trainer.final_eval_episodes=4", "logger.progress=false", "threads=1"]
# trainer=perception: the `tiny` preset with a 64x64 camera (the depth nets' ResNet18 needs more than
# 32 rows), recorded once per session into a temporary data root; a few steps, validation twice, a
# few frames for the scale factor and the examples
TINY_DATASET = ["dataset=tiny", "dataset.name=tiny_64x64", "dataset.sim.camera.height=64"]
TINY_PERCEPTION = [*TINY_DATASET, "trainer.total_steps=4", "trainer.epochs=0", "trainer.batch_size=2",
                   "trainer.val_every_steps=2", "trainer.log_every_steps=2", "trainer.scale_images=4",
                   "trainer.eval_batch_size=4", "trainer.examples=2", "trainer.patches_per_frame=4",
                   "logger.progress=false", "threads=1"]


def repository_experiments() -> list[str]:
    """The experiments the repository ships (``make tune`` installs ``<exp>_tuned`` overlays of a
    user's searches beside them, git-ignored)."""
    from uwrl.paths import known_options

    return [e for e in known_options("exp") if not e.endswith("_tuned")]


def compose_cfg(overrides=()):
    from uwrl.config import compose_config

    return compose_config(list(overrides))


@pytest.fixture(scope="session")
def tiny_data_root(tmp_path_factory):
    """A data root holding the tests' perception dataset, recorded once per session (never the repo's data/)."""
    from uwrl.data.record import ensure_dataset

    root = tmp_path_factory.mktemp("data")
    ensure_dataset(compose_cfg(TINY_DATASET), root=root, progress=False)
    return root


@pytest.fixture
def train_tiny(tmp_path, request, monkeypatch):
    """Run one experiment (by default the DQN one the generic tests exercise) in-process with the tiny
    budget; returns (final metrics, run dir)."""
    from uwrl.train.runner import run_experiment

    def go(exp="arm_dqn_a", extra=(), run_dir=None):
        base = compose_cfg([f"exp={exp}", *extra])
        if base.trainer.name == "perception":
            monkeypatch.setenv("UWRL_DATA_DIR", str(request.getfixturevalue("tiny_data_root")))
        tiny = {"evaluate": TINY_EVALUATE, "perception": TINY_PERCEPTION}.get(base.trainer.name, TINY)
        if base.trainer.name == "perception" and base.dataset.simulator == "quadrotor":   # waypoint labels
            tiny = [o for o in tiny if not o.startswith("dataset")] + ["dataset=quad_tiny"]
        if base.task.name == "underwater_obstacle":
            tiny = [*tiny, *TINY_OBSTACLE]
        elif base.task.name.startswith("quad_"):
            tiny = [*tiny, *TINY_QUAD]
        if base.perception.name != "none" and base.trainer.name != "perception":   # a model in the loop
            tiny = [*tiny, f"perception.checkpoint={tiny_perception_checkpoint(base.perception.name, tmp_path)}"]
        if base.algo.name == "wpnet":                                   # a waypoint net in the loop
            tiny = [*tiny, f"algo.checkpoint={tiny_perception_checkpoint('wpnet', tmp_path)}"]
        expert = TINY_EXPERT[base.algo.expert] if base.algo.name == "dagger" else []
        if base.algo.get("init_from"):                                  # a trained run to start from
            tiny = [*tiny, f"algo.init_from={tiny_init_source(base.algo.init_from, tmp_path, tiny)}"]
        overrides = [f"exp={exp}", *tiny, *TINY_ALGO[base.algo.name], *expert, *extra]
        cfg = compose_cfg(overrides)
        d = run_dir or tmp_path / f"{exp}-{len(list(tmp_path.iterdir()))}"
        d.mkdir(parents=True, exist_ok=True)
        return run_experiment(cfg, d, multirun=False, overrides=overrides), d

    return go


def run_cli(module: str, *args: str, cwd=None, env=None, timeout: float = 300):
    """Run ``python -m uwrl.cli.<module> args`` as a user would; returns the CompletedProcess."""
    import subprocess
    import sys

    full_env = {**os.environ, "OMP_NUM_THREADS": "1", **(env or {})}
    full_env.pop("UWRL_DEBUG", None)
    return subprocess.run([sys.executable, "-m", f"uwrl.cli.{module}", *args], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=timeout)


def assert_clean_failure(proc, *words: str, max_lines: int = 6) -> str:
    """Bad input: exit != 0, no traceback, at most ``max_lines`` lines, and the message names ``words``."""
    out = (proc.stderr + proc.stdout).strip()
    assert proc.returncode != 0, f"exit 0 on bad input:\n{out}"
    assert "Traceback" not in out, out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) <= max_lines, f"{len(lines)} lines:\n{out}"
    for w in words:
        assert w.lower() in out.lower(), f"{w!r} not in:\n{out}"
    return out
