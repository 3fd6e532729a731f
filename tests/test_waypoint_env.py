"""Seed-004 AUV waypoint task: API checks, the seed's reward, bounds, frames, batching."""
import math
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import uwrl  # noqa: F401  (registers uwrl/UnderwaterWaypoint-v0)
from uwrl.envs.underwater_waypoint import (
    SEED_TEST_WAYPOINT, UnderwaterWaypointEnv, WaypointBatch, WaypointSettings, make_underwater_waypoint,
    success_key, waypoint_reward,
)
from uwrl.registry import TASKS

ZERO = np.zeros(5)


def placed(n=1, d=None, waypoint=SEED_TEST_WAYPOINT, yaw=0.0, **settings):
    """A core whose vehicles start at the origin (or d metres south of the waypoint) at rest."""
    core = WaypointBatch(n, WaypointSettings(**settings), seed=0)
    start = np.zeros(6)
    if d is not None:
        start[:3] = np.asarray(waypoint) - np.array([d, 0.0, 0.0])
    start[5] = yaw
    obs = core.reset(waypoints=waypoint, start=start)
    return core, obs


def test_gymnasium_env_passes_check_env():
    from gymnasium.utils.env_checker import check_env

    check_env(UnderwaterWaypointEnv())
    env = gym.make("uwrl/UnderwaterWaypoint-v0", waypoint_mode="fixed", displacement_frame="body")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs.shape == (12,)
    np.testing.assert_allclose(obs[:3], SEED_TEST_WAYPOINT)   # seed test: (0,0,0) -> (2,2,0), yaw 0


def test_torchrl_face_passes_check_env_specs():
    from torchrl.envs.utils import check_env_specs

    from uwrl.envs.torchrl_env import BatchedTorchEnv

    env = BatchedTorchEnv(WaypointBatch(8, seed=0), obs_key="observation", info_keys=("success",))
    check_env_specs(env)
    td = env.rollout(5)
    assert td["next", "observation"].shape == (8, 5, 12) and td["next", "pose"].shape == (8, 5, 10)


@pytest.mark.parametrize("d, expected", [(0.5, 10.0), (1.999, 10.0), (2.0, -1.0), (3.175, -5.5),
                                         (4.35, -10.0), (4.36, -10.0), (9.0, -10.0)])
def test_seed_reward_at_hand_picked_distances(d, expected):
    # stage 1: beta 2.00, beta_max 4.35; midway 3.175 -> -5.5
    assert waypoint_reward(d, 2.0, 4.35) == pytest.approx(expected, abs=1e-5)
    # through the env: the vehicle at rest d m from the waypoint (bound wider so it does not end)
    core, _ = placed(1, d=d, waypoint=(0.0, 0.0, 0.0), bound=10.0, waypoint_radius=3.0)
    _, r, term, _, info = core.step(ZERO[None])
    assert info["distance"][0] == pytest.approx(d, abs=1e-5)
    assert r[0] == pytest.approx(expected, abs=1e-4) and not term[0]


def test_set_stage_changes_the_reward_thresholds():
    core, _ = placed(3, d=0.4, waypoint=(0.0, 0.0, 0.0))
    assert core.step(np.zeros((3, 5)))[1][0] == 10.0
    core.set_stage(beta=0.25, beta_max=2.50)               # the seed's last stage
    r = core.step(np.zeros((3, 5)))[1]
    np.testing.assert_allclose(r, -1.0 - 9.0 * (0.4 - 0.25) / 2.25, atol=1e-4)
    assert core.describe()["beta"] == 0.25
    with pytest.raises(ValueError, match="beta < beta_max"):
        core.set_stage(beta=3.0, beta_max=2.0)
    with pytest.raises(ValueError, match="cannot change vehicle"):
        core.set_stage(vehicle="bluerov2_heavy")


def test_leaving_the_bound_terminates():
    core, _ = placed(1, d=4.40, waypoint=(0.0, 0.0, 0.0), bound_from="goal")
    _, r, term, trunc, info = core.step(ZERO[None])
    assert term[0] and not trunc[0] and r[0] == -10.0 and not info["success"][0]
    core, _ = placed(1, d=4.30, waypoint=(0.0, 0.0, 0.0), bound_from="goal")
    assert not core.step(ZERO[None])[2][0]
    # measured from the origin: 4.4 m north of the origin, waypoint 2 m away
    core = WaypointBatch(2, WaypointSettings(bound_from="origin"))
    core.reset(waypoints=(2.5, 0.0, 0.0), start=[[4.4, 0, 0, 0, 0, 0], [4.3, 0, 0, 0, 0, 0]])
    np.testing.assert_array_equal(core.step(np.zeros((2, 5)))[2], [True, False])


def test_truncation_and_success_judged_on_the_final_distance():
    core, _ = placed(2, d=0.0, max_steps=5)
    core.reset(waypoints=SEED_TEST_WAYPOINT, start=[[2.0, 2.0, 0, 0, 0, 0], [1.8, 2.0, 0, 0, 0, 0]])
    for t in range(5):
        _, _, term, trunc, info = core.step(np.zeros((2, 5)))
        if t < 4:   # not over yet: no success flagged, though vehicle 0 sits on the waypoint
            assert not info["success"].any() and not trunc.any()
    assert trunc.all() and not term.any()
    np.testing.assert_array_equal(info[success_key(0.25)], [True, True])
    np.testing.assert_array_equal(info[success_key(0.10)], [True, False])
    np.testing.assert_array_equal(info["success"], info["success_10cm"])
    np.testing.assert_allclose(info["distance"], [0.0, 0.2], atol=1e-5)


@pytest.mark.parametrize("bad", [np.nan, np.inf, 1.5, -1.01])
def test_bad_action_raises_one_line(bad):
    core, _ = placed(2)
    a = np.zeros((2, 5))
    a[1, 3] = bad
    with pytest.raises(ValueError) as e:
        core.step(a)
    assert "\n" not in str(e.value) and "rows [1]" in str(e.value)
    with pytest.raises(ValueError, match="shape"):
        core.step(np.zeros((2, 4)))


def test_zero_thrust_no_current_stays_put():
    core, obs0 = placed(4, waypoint=(1.0, -2.0, 0.5))
    for _ in range(100):   # 10 s
        obs, *_ = core.step(np.zeros((4, 5)))
    np.testing.assert_allclose(obs[:, 6:], 0.0, atol=1e-9)     # body velocities
    np.testing.assert_allclose(obs[:, :6], obs0[:, :6], atol=1e-7)  # displacement and attitude
    assert core.model.current is None


def test_batched_equals_one_by_one():
    rng = np.random.default_rng(5)
    wps = rng.uniform(-2, 2, (4, 3))
    starts = np.concatenate([rng.uniform(-0.5, 0.5, (4, 3)), rng.uniform(-0.3, 0.3, (4, 3))], 1)
    actions = rng.uniform(-1, 1, (40, 4, 5))
    batch = WaypointBatch(4)
    batch.reset(waypoints=wps, start=starts)
    singles = [WaypointBatch(1) for _ in range(4)]
    for i, s in enumerate(singles):
        s.reset(waypoints=wps[i], start=starts[i])
    for t in range(40):
        ob, rb, tb, _, ib = batch.step(actions[t])
        for i, s in enumerate(singles):
            o, r, term, _, info = s.step(actions[t, i:i + 1])
            np.testing.assert_allclose(ob[i], o[0], rtol=1e-6, atol=1e-6)
            assert rb[i] == pytest.approx(r[0], abs=1e-5) and tb[i] == term[0]
            assert ib["distance"][i] == pytest.approx(info["distance"][0], abs=1e-6)
    assert np.abs(ob[:, 6:9]).max() > 0.05   # the vehicles really moved


def test_goal_displacement_frames_with_the_vehicle_yawed_90_degrees():
    """Waypoint (2, 2, 0) NED = 2 m north, 2 m east. Yawed +90 deg (nose east, right side south),
    the body-frame displacement is 2 m ahead and 2 m to the left: (2, -2, 0)."""
    _, w = placed(1, yaw=math.pi / 2, displacement_frame="world")
    _, b = placed(1, yaw=math.pi / 2, displacement_frame="body")
    np.testing.assert_allclose(w[0, :3], [2.0, 2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(b[0, :3], [2.0, -2.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(w[0, 3:6], [0.0, 0.0, math.pi / 2], atol=1e-6)
    # at (2, 0, 0) facing north the waypoint is straight to starboard (east): body (0, 2, 0)
    core = WaypointBatch(1, WaypointSettings(displacement_frame="body"))
    np.testing.assert_allclose(core.reset(waypoints=SEED_TEST_WAYPOINT, start=[2, 0, 0, 0, 0, 0])[0, :3], [0, 2, 0], atol=1e-6)
    # full surge while facing east moves the vehicle east: the east displacement shrinks, north stays
    core, _ = placed(1, yaw=math.pi / 2, displacement_frame="world")
    for _ in range(30):
        obs, *_ = core.step(np.array([[1.0, 1.0, 0.0, 0.0, 0.0]]))
    assert obs[0, 1] < 1.5 and abs(obs[0, 0] - 2.0) < 0.05 and obs[0, 6] > 0.5
    # a yaw of 180 deg flips the body displacement's sign
    _, b = placed(1, yaw=math.pi, displacement_frame="body")
    np.testing.assert_allclose(b[0, :3], [-2.0, -2.0, 0.0], atol=1e-6)


def test_random_waypoints_inside_the_sampling_region_and_reproducible():
    s = WaypointSettings(waypoint_radius=2.5, waypoint_min_distance=0.5, waypoint_box=(3.0, 3.0, 1.0))
    a, b = WaypointBatch(2000, s, seed=3), WaypointBatch(2000, s, seed=3)
    a.reset(), b.reset()
    np.testing.assert_array_equal(a.waypoint, b.waypoint)
    r = np.linalg.norm(a.waypoint, axis=1)
    assert r.max() <= 2.5 and r.min() >= 0.5 and np.abs(a.waypoint[:, 2]).max() <= 1.0
    assert np.abs(a.waypoint[:, :2]).max() > 2.0   # the whole region is used
    old = a.waypoint.copy()
    mask = np.zeros(2000, bool)
    mask[:10] = True
    a.reset(mask)
    assert (a.waypoint[:10] != old[:10]).all() and (a.waypoint[10:] == old[10:]).all()
    fixed = WaypointBatch(3, WaypointSettings(waypoint_mode="fixed"))
    np.testing.assert_array_equal(fixed.reset()[:, :3], np.tile(SEED_TEST_WAYPOINT, (3, 1)))


def test_settings_are_checked():
    with pytest.raises(ValueError, match="integer number of physics steps"):
        WaypointSettings(physics_hz=25, control_period=0.1)
    with pytest.raises(ValueError, match="beta < beta_max"):
        WaypointSettings(beta=3.0, beta_max=2.0)
    with pytest.raises(ValueError, match="inside bound"):
        WaypointSettings(waypoint_radius=5.0)
    with pytest.raises(ValueError, match="displacement_frame"):
        WaypointSettings(displacement_frame="ned")


def test_current_moves_a_passive_vehicle_downstream():
    core = WaypointBatch(2, WaypointSettings(current_mean=(0.2, 0.0, 0.0)))
    core.reset(waypoints=(3.0, 0.0, 0.0), start=np.zeros(6))
    for _ in range(100):
        core.step(np.zeros((2, 5)))
    assert core.model.position[:, 0].min() > 0.5   # drifted north with the current


def test_task_factory_and_recording_faces():
    cfg = SimpleNamespace(**{**WaypointSettings().__dict__, "name": "underwater_waypoint", "waypoint_mode": "fixed"})
    core = TASKS.get("underwater_waypoint")(cfg, None, 3, 7)
    assert core is not None and make_underwater_waypoint is TASKS.get("underwater_waypoint")
    core.reset()
    assert core.camera_topic is None and core.pose_vector().shape == (3, core.pose_size)
    topics = core.pose_topics(core.pose_vector()[0])
    np.testing.assert_allclose(topics["/auv/waypoint"][0], SEED_TEST_WAYPOINT)
    np.testing.assert_allclose(topics["/auv/heading"][1], [0.5, 0.0, 0.0], atol=1e-6)   # facing north
    assert core.describe()["bound"] == 4.35
    with pytest.raises(ValueError, match="state only"):
        make_underwater_waypoint(cfg, object(), 1, 0)
