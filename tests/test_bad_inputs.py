"""Bad input, as a user types it: every case fails with a short error that names the fault (exit != 0,
no traceback, <= 6 lines) and leaves no run directory behind. The CLI cases fail at preflight,
before Hydra starts, so each costs one Python start-up; the few that fail later are marked slow."""
import gymnasium as gym
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

import uwrl  # noqa: F401  (registers the Gymnasium ids)
from conftest import assert_clean_failure, compose_cfg, run_cli
from uwrl.cli.common import CONF_DIR

SLOW = pytest.mark.slow      # one start-up (~4 s idle) per case: a fast case per class, the rest slow
NO_GPU = pytest.mark.skipif(torch.cuda.is_available(), reason="device=cuda is an error only where torch sees no GPU")
NAN_TASK = [  # (exp, override, the words the error must hold)
    ("arm_dqn_a", "task.dtheta=nan", ["dtheta", "nan", "task.dtheta="]),
    pytest.param("arm_dqn_a", "task.success_radius=nan", ["success_radius", "nan"], marks=SLOW),
    pytest.param("arm_dqn_b", "task.noise_std=nan", ["noise_std", "nan"], marks=SLOW),
    pytest.param("arm_dqn_c", "task.target_speed=inf", ["target_speed", "inf"], marks=SLOW),
    pytest.param("arm_dqn_a_potential", "task.reward_scale=0", ["reward_scale", "0"], marks=SLOW),
    pytest.param("arm_dqn_a", "task.max_steps=0", ["max_steps", "integer >= 1"], marks=SLOW),
    ("auv_waypoint_ppo", "task.beta=nan", ["beta", "nan"]),
    pytest.param("auv_waypoint_ppo", "task.current_std=-1", ["current_std", "-1"], marks=SLOW),
    ("obstacle_straight", "task.max_surge=inf", ["max_surge", "inf"]),
    pytest.param("obstacle_straight", "task.collision_penalty=nan", ["collision_penalty", "nan"], marks=SLOW),
    pytest.param("quickstart", "sim.link_width=nan", ["link_width", "nan"], marks=SLOW),
]

CONFIG = [  # (arguments, the words the error must hold)
    (["exp=nosuch"], ["unknown exp 'nosuch'", "known:", "quickstart"]),
    pytest.param(["exp=quickstart", "algo=nosuch"], ["unknown algo 'nosuch'", "known:", "dqn"], marks=SLOW),
    pytest.param(["exp=quickstart", "sim=nosuch"], ["unknown sim 'nosuch'", "known:", "arm2d"], marks=SLOW),
    (["exp=quickstart", "algo.lrr=1"], ["algo.lrr", "fix"]),
    pytest.param(["exp=quickstart", "+algo.lrr=1"], ["algo.lrr", "fix"], marks=SLOW),
    (["exp=quickstart", "trainer.total_frames=abc"], ["trainer.total_frames", "abc"]),
    (["exp=quickstart", "trainer.total_frames=-5"], ["trainer.total_frames must be > 0"]),
    pytest.param(["exp=quickstart", "trainer.frames_per_batch=30"], ["multiple of trainer.num_envs"], marks=SLOW),
    pytest.param(["exp=arm_dqn_a", "algo.target_update=sometimes"], ["algo.target_update must be hard or soft"], marks=SLOW),
    pytest.param(["exp=quickstart", "seed=-1"], ["seed must be in"], marks=SLOW),
    pytest.param(["exp=quickstart", "threads=-2"], ["threads must be >= 0", "-2"], marks=SLOW),
    pytest.param(["exp=quickstart", "device=cuda"], ["device=cuda", "no CUDA GPU", "device=cpu"], marks=[SLOW, NO_GPU]),
    pytest.param(["exp=quickstart", "device=gpu"], ["device must be auto, cpu, cuda", "gpu", "device=cpu"], marks=SLOW),
    pytest.param(["exp=quickstart", "trainer.total_frames"], ["bad override"], marks=SLOW),
    (["exp=d3qn_monodepth", "perception.checkpoint=/nonexistent/model.pt"], ["/nonexistent/model.pt", "does not exist"]),
    (["exp=quickstart", "resume=/nonexistent/run"], ["no checkpoint", "/nonexistent/run", "fix"]),
]


def _ids(cases, pick):
    return [pick(c.values if hasattr(c, "values") else c) for c in cases]


def _train(tmp_path, *args):
    proc = run_cli("train", *args, f"hydra.run.dir={tmp_path}/run", cwd=CONF_DIR.parent, timeout=180)
    assert not (tmp_path / "run").exists(), "a failed command left a run directory"
    return proc


@pytest.mark.parametrize("args, words", CONFIG, ids=_ids(CONFIG, lambda c: " ".join(c[0])))
def test_bad_config_fails_at_preflight(tmp_path, args, words):
    proc = _train(tmp_path, *args)
    out = assert_clean_failure(proc, *words)
    assert proc.returncode == 2 and len(out.splitlines()) == 1                # one line, before Hydra started
    assert out.startswith(("uwrl: config error", "uwrl: bad override"))


@pytest.mark.parametrize("exp, override, words", NAN_TASK, ids=_ids(NAN_TASK, lambda c: c[1]))
def test_bad_task_settings_fail_at_preflight_naming_the_key(tmp_path, exp, override, words):
    proc = _train(tmp_path, f"exp={exp}", override)
    out = assert_clean_failure(proc, *words, "fix")
    assert proc.returncode == 2 and len(out.splitlines()) == 1 and out.startswith("uwrl: config error")


def _fake_run(tmp_path, exp="quickstart"):
    """A run directory as resume sees it: the config it ran with and a checkpoint file."""
    run = tmp_path / "old"
    (run / "checkpoints").mkdir(parents=True)
    OmegaConf.save(compose_cfg([f"exp={exp}"]), run / "config.yaml")
    (run / "checkpoints" / "last.pt").write_bytes(b"")
    return run


def test_resume_that_changes_a_non_resumable_key_fails_at_preflight(tmp_path):
    run = _fake_run(tmp_path)
    before = sorted(p.name for p in run.rglob("*"))
    out = assert_clean_failure(_train(tmp_path, "exp=quickstart", f"resume={run}", "algo.lr=0.5"),
                               "algo.lr cannot change", "fix")
    assert "uwrl: config error" in out
    assert sorted(p.name for p in run.rglob("*")) == before                  # the run is as it was


@pytest.mark.slow
def test_resume_of_a_directory_without_a_checkpoint_fails_at_preflight(tmp_path):
    run = _fake_run(tmp_path)
    (run / "checkpoints" / "last.pt").unlink()
    assert_clean_failure(_train(tmp_path, "exp=quickstart", f"resume={run}"), "no checkpoint", "last.pt", "fix")


def test_algo_the_trainer_cannot_train_fails_and_leaves_nothing(tmp_path):
    """The algorithm chooses its trainer; a contrary trainer= is caught before Hydra starts."""
    assert_clean_failure(_train(tmp_path, "exp=arm_dqn_a", "trainer=onpolicy", "threads=1"),
                         "trained by trainer=offpolicy", "fix: drop the trainer=")


@pytest.mark.slow
def test_unknown_network_fails_in_set_up_and_leaves_nothing(tmp_path):
    """Caught while the algorithm is built, after the run directory was made: it is removed."""
    assert_clean_failure(_train(tmp_path, "exp=quickstart", "algo.network=nosuch", "threads=1"),
                         "unknown network 'nosuch'", "nature_cnn")


@pytest.mark.slow
def test_make_eval_of_a_non_run_fails_in_one_line(tmp_path):
    assert_clean_failure(run_cli("evaluate", str(tmp_path / "nosuch"), cwd=CONF_DIR.parent), "not a directory", "fix")
    assert_clean_failure(run_cli("evaluate", str(tmp_path), cwd=CONF_DIR.parent), "config.yaml missing", "fix")


# -- the Gymnasium faces ---------------------------------------------------------------------
@pytest.mark.parametrize("action", [1.7, 2.0, np.float64(1.0), np.array(3.0), True, "1", None, np.array([1, 2])])
def test_arm_env_rejects_a_non_integer_action(action):
    env = gym.make("uwrl/ArmReach-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="arm_reach: action .* is not an integer index .*fix"):
        env.step(action)


@pytest.mark.parametrize("kwargs, key", [(dict(dtheta=float("nan")), "dtheta"),
                                         (dict(target_speed=float("inf")), "target_speed"),
                                         (dict(reward="potential", reward_scale=0.0), "reward_scale")])
def test_arm_env_rejects_bad_settings(kwargs, key):
    with pytest.raises(ValueError, match=f"arm_reach: {key} must be a finite number"):
        gym.make("uwrl/ArmReach-v0", **kwargs)


def test_obstacle_env_rejects_a_float_action():
    env = gym.make("uwrl/UnderwaterObstacle-v0", sim={"camera": {"width": 32, "height": 24}}, max_steps=5)
    try:
        env.reset(seed=0)
        for action in (2.0, np.float32(1.0), 1.5):
            with pytest.raises(ValueError, match="underwater_obstacle: action .* is not an integer index"):
                env.step(action)
        env.step(np.int64(2))                                # an integer index still steps
    finally:
        env.close()


# -- the underwater tasks' settings: one case per class of key --------------------------------
NAN, INF = float("nan"), float("inf")
UNDERWATER = [  # (task, settings, the key the error names)
    ("waypoint", dict(beta=NAN), "beta"),                         # finite > 0
    ("waypoint", dict(bound=INF), "bound"),
    ("waypoint", dict(beta=True), "beta"),                        # a bool is no number
    ("waypoint", dict(start_yaw_range=NAN), "start_yaw_range"),   # finite >= 0
    ("waypoint", dict(max_steps=NAN), "max_steps"),               # integer >= 1
    ("waypoint", dict(max_steps=2.5), "max_steps"),
    ("waypoint", dict(waypoint=[0.0, NAN, 0.0]), "waypoint"),     # 3-vector
    ("waypoint", dict(success_radius=[NAN]), "success_radius"),   # list of radii
    ("waypoint", dict(success_radius="a"), "success_radius"),
    ("waypoint", dict(bound_from="moon"), "bound_from"),          # choice
    ("obstacle", dict(max_surge=NAN), "max_surge"),               # finite > 0
    ("obstacle", dict(control_hz=INF), "control_hz"),             # null or finite > 0
    ("obstacle", dict(collision_penalty=-INF), "collision_penalty"),   # finite <= 0
    ("obstacle", dict(max_steps=INF), "max_steps"),               # integer >= 1
    ("obstacle", dict(linear_speeds=[NAN]), "linear_speeds"),     # list of finite numbers
    ("obstacle", dict(image_size=[84.5, 84]), "image_size"),      # integer pair
    ("obstacle", dict(reward="more"), "reward"),                  # choice
]


@pytest.mark.parametrize("task, settings, key", UNDERWATER, ids=[f"{t}-{k}-{v!r}" for t, s, k in UNDERWATER
                                                                for v in [s[k]]])
def test_underwater_settings_reject_each_class_of_bad_value(task, settings, key):
    from uwrl.envs.underwater_obstacle import ObstacleSettings
    from uwrl.envs.underwater_waypoint import WaypointSettings

    cls = {"waypoint": WaypointSettings, "obstacle": ObstacleSettings}[task]
    with pytest.raises(ValueError) as e:
        cls(**settings)
    msg = str(e.value)
    assert msg.startswith(f"underwater_{task}: {key} ") and "fix" in msg and "\n" not in msg
