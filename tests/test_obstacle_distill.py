"""The obstacle field's DAgger students (conf/exp/obstacle_distill_{depth,rgb}.yaml): the student
reads the camera alone while the expert labels from the core's true state, a depth student reads
depth as DQN does (so algo.init_from carries it into DQN), and its inverse-depth input."""
import numpy as np
import pytest
import torch

from tests.conftest import TINY_OBSTACLE, compose_cfg
from uwrl.algos.networks import ObstacleCNNInverseDepth

SMALL = [*TINY_OBSTACLE, "threads=1", "algo.buffer_size=100", "+algo.expert_settings.cell=0.5"]


def test_inverse_depth_input_is_one_metre_over_depth_plus_one_metre():
    far = 30.0                                             # the obstacle camera's far plane (m)
    d = torch.tensor([0.0, 0.5, 1.0, 5.0, 30.0])
    got = ObstacleCNNInverseDepth((1, 96, 128)).prepare((d / far).reshape(1, 1, 1, -1)).flatten()
    assert torch.allclose(got, 1.0 / (d + 1.0), atol=1e-6)
    assert got[1] - got[3] > 0.45                          # 0.5-5 m span most of the input range


@pytest.mark.parametrize("exp, key, dtype", [("obstacle_distill_depth", "depth", torch.float32),
                                             ("obstacle_distill_rgb", "pixels", torch.uint8)])
def test_the_student_sees_the_camera_alone_and_the_expert_labels_the_core(exp, key, dtype):
    from uwrl.build import make_algo, make_env

    cfg = compose_cfg([f"exp={exp}", *SMALL])
    env = make_env(cfg, 2, seed=1000)
    keys = set(env.observation_spec.keys()) - {"pose", "success"}     # the episode tracker's info keys
    assert keys == {key}                                   # no privileged_state / privileged_map
    assert env.observation_spec[key].dtype == dtype
    algo = make_algo(cfg, env)
    assert algo.obs_key == key                             # what the student's network reads
    algo.attach_expert(env.core)
    env.core.reset()
    labels = algo.labels(env.core)
    assert labels.shape == (2, 10) and labels.dtype == np.bool_ and labels.any(1).all()
    a = algo.expert_action(labels, env.core)
    assert labels[np.arange(2), a].all()                   # the expert drives with one of its optimal actions
    want = 1.0 / 30.0 if key == "depth" else 1.0           # depth in far-plane units, as DQN's Q-network reads it
    assert algo.net.obs_scale == pytest.approx(want)
    env.close()


def test_a_depth_student_and_dqn_read_the_depth_map_alike():
    from uwrl.build import make_algo, make_env

    dqn_cfg = compose_cfg(["exp=d3qn_simdepth", *SMALL[:-1], "algo.network=obstacle_cnn_invdepth",
                           "algo.learning_starts=10", "sim.renderer=raycast"])
    cfg = compose_cfg(["exp=obstacle_distill_depth", *SMALL])
    env = make_env(cfg, 1, seed=1000)
    student, dqn = make_algo(cfg, env), make_algo(dqn_cfg, env)
    assert student.net.obs_scale == dqn.qnet.obs_scale
    env.close()
