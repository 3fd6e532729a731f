"""Quadrotor tasks (issue 16 §3) and the privileged map expert (§4): flight sanity against kinematics
(a straight line at the speed cap, a 1 m waypoint, a trunk in the way), the frames of the actions,
determinism per seed, the one-line errors of bad actions, and the expert on a forest."""
import math

import gymnasium as gym
import numpy as np
import pytest

import uwrl  # noqa: F401  (registers the Gymnasium ids)
from conftest import assert_clean_failure, run_cli
from uwrl.algos.quad_expert import QuadExpert, QuadExpertConfig
from uwrl.cli.common import CONF_DIR
from uwrl.envs.quad_flight import QuadFlightBatch, QuadObstacleSettings, QuadWaypointSettings
from uwrl.sim.quad_scenes import QuadObstacle, QuadScene, generate_quad_scene
from uwrl.splits import split_seed

EMPTY = {"scene": {"density": 0.0, "length": 10.0, "texture": False}}     # a 10 m field with nothing in it
TEST = split_seed("test")
STRAIGHT = [1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]                              # 1.5 m ahead, same heading


def waypoint_core(n=1, sim=EMPTY, **kw):
    kw = {"start_east": 0.0, "start_yaw_deg": 0.0, **kw}
    return QuadFlightBatch("quad_waypoint", n, QuadWaypointSettings(**kw), sim=sim, seed=TEST)


def fly(core, action, steps):
    out = None
    for _ in range(steps):
        out = core.step(np.tile(action, (core.n, 1)))
        if (out[2] | out[3]).all():
            break
    return out


def test_straight_ahead_in_an_empty_field_crosses_the_north_line_at_the_speed_cap():
    core = waypoint_core()
    core.reset()
    steps = 0
    for steps in range(1, 60):
        _, r, term, trunc, info = core.step(np.array([STRAIGHT]))
        if term[0] or trunc[0]:
            break
    assert term[0] and info["success"][0] and not info["collision"][0]
    t = steps * 0.25
    assert 10.0 / 1.5 <= t <= 10.0 / 1.5 + 1.5             # never faster than the cap; ~1 s to accelerate
    assert 10.0 <= info["distance_made_good"][0] < 10.0 + 1.5 * 0.25
    assert info["mean_speed"][0] <= 1.5 + 1e-3
    assert abs(info["pose"][0, 1]) < 0.02 and abs(-info["pose"][0, 2] - 1.5) < 0.05    # on the line, 1.5 m up
    assert info["collision_free_distance"][0] == pytest.approx(info["distance_made_good"][0], rel=0.02)


def test_a_waypoint_one_metre_ahead_is_reached_and_the_frames_are_ned_frd():
    """Forward of a north heading is north, right is east, down lowers the drone; a 90 deg relative
    yaw turns it to face east."""
    core = waypoint_core()
    core.reset()
    start = core.pos[0].copy()
    goal = start + np.array([1.0, 0.5, -0.5])                # 1 m north, 0.5 m east, 0.5 m up
    for _ in range(16):                                       # 4 s; the remaining vector each step
        d = goal - core.pos[0]
        yaw = core.yaw[0]
        fwd, right = math.cos(yaw) * d[0] + math.sin(yaw) * d[1], -math.sin(yaw) * d[0] + math.cos(yaw) * d[1]
        rel = math.pi / 2 - yaw                                # face east
        core.step(np.array([[fwd, right, d[2], 0.0, 0.0, math.sin(rel / 2), math.cos(rel / 2)]]))
    assert np.linalg.norm(core.pos[0] - goal) < 0.03
    assert core.yaw[0] == pytest.approx(math.pi / 2, abs=0.02)
    core.reset()
    fly(core, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], 1)        # 0.25 s toward a point 1 m ahead: moving north only
    assert core.vel[0, 0] > 0.3 and abs(core.vel[0, 1]) < 0.01


def test_collision_with_a_trunk_ends_the_episode_where_the_trunk_is():
    base = generate_quad_scene({"density": 0.0, "length": 10.0, "texture": False}, TEST)
    r = 0.3
    trunk = QuadObstacle("trunk", (5.0, 0.0, -6.0), (2 * r, 2 * r, 12.0))
    scene = QuadScene([trunk, *base.obstacles], base.config, TEST)
    core = waypoint_core()
    core.reset(scene=scene)
    _, rew, term, trunc, info = fly(core, STRAIGHT, 60)
    assert term[0] and info["collision"][0] and not info["success"][0]
    assert rew[0] == -10.0
    contact = 5.0 - r - core.airframe.collision_radius     # the body's cylinder meets the trunk's
    assert info["distance_made_good"][0] == pytest.approx(contact, abs=0.05)
    assert info["collision_free_distance"][0] == pytest.approx(contact, abs=0.05)
    assert info["min_clearance"][0] <= core.cfg.contact_tolerance + 1e-3


def test_same_seed_same_scenes_starts_and_flight():
    def run(seed):
        core = QuadFlightBatch("quad_obstacle", 2, QuadObstacleSettings(), sim={"scene": {"length": 8.0}}, seed=seed)
        obs = [core.reset()]
        for k in range(6):
            obs.append(core.step(np.array([[0.5, 0.0, 0.3], [0.2, -0.5, -0.2]]))[0])
        return core, obs

    (a, oa), (b, ob), (c, _) = run(TEST), run(TEST), run(TEST + 7)
    assert np.array_equal(a.pose_vector(), b.pose_vector())
    assert all(np.array_equal(x["depth"], y["depth"]) and np.array_equal(x["state"], y["state"]) for x, y in zip(oa, ob))
    assert not np.array_equal(a.scene_seeds, c.scene_seeds) and not np.allclose(a.start, c.start)
    for core in (a, c):                                        # the start draws lie in their ranges
        assert np.all(np.abs(core.start[:, 1]) <= 5.0) and np.all(np.abs(core.start_yaw) <= math.radians(30.0))
        assert np.all(core.start[:, 0] == 0.0) and np.allclose(-core.start[:, 2], 1.5, atol=1e-6)


def test_obstacle_task_speeds_and_yaw_rate_follow_the_action():
    core = QuadFlightBatch("quad_obstacle", 1, QuadObstacleSettings(start_east=0.0, start_yaw_deg=0.0), sim=EMPTY,
                           seed=TEST)
    obs = core.reset()
    assert obs["depth"].shape == (1, 1, 48, 64) and obs["state"].shape == (1, 6)
    fly(core, [1.0, 0.0, 0.0], 24)                             # full forward for 2 s: 2 m/s north
    assert core.vel[0, 0] == pytest.approx(2.0, abs=0.1) and abs(core.vel[0, 1]) < 0.02
    core.reset()
    fly(core, [-1.0, -1.0, 1.0], 12)                           # hover, climb at 0.5 m/s, turn right at 1.5 rad/s, 1 s
    assert core.yaw[0] == pytest.approx(1.5, abs=0.25)          # lags the command by the yaw loop's ~0.1 s
    assert -core.pos[0, 2] - 1.5 == pytest.approx(0.5, abs=0.12)
    assert np.linalg.norm(core.pos[0, :2]) < 0.05


def test_depth_is_min_pooled_so_a_close_trunk_is_not_averaged_away():
    base = generate_quad_scene({"density": 0.0, "length": 10.0, "texture": False}, TEST)
    scene = QuadScene([QuadObstacle("trunk", (2.0, 0.0, -6.0), (0.3, 0.3, 12.0)), *base.obstacles], base.config, TEST)
    core = QuadFlightBatch("quad_obstacle", 1, QuadObstacleSettings(start_east=0.0, start_yaw_deg=0.0), sim=EMPTY,
                           seed=TEST)
    core.reset(scene=scene)
    full = core._depth_full[0]
    pooled = core._depth[0, 0]
    assert pooled.min() == pytest.approx(full.min())             # the nearest point survives pooling
    cam_x = core.airframe.camera_mount[0]
    assert pooled.min() == pytest.approx(2.0 - 0.15 - cam_x, abs=0.05)   # the trunk's face, straight ahead


@pytest.mark.parametrize("action, words", [
    ([np.nan, 0, 0, 0, 0, 0, 1], ["NaN", "nothing is clipped"]),
    ([2.5, 2.5, 0, 0, 0, 0, 1], ["3.54 m", "max_waypoint=3", "nothing is clipped"]),
    ([1.0, 0, 0, 0, 0, 0, 0], ["zero quaternion", "fix"]),
])
def test_bad_waypoint_actions_are_one_line_errors_and_change_nothing(action, words):
    core = waypoint_core()
    core.reset()
    before = core.pose_vector().copy()
    with pytest.raises(ValueError) as e:
        core.step(np.array([action], np.float64))
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg
    assert np.array_equal(core.pose_vector(), before)


def test_bad_obstacle_actions_are_one_line_errors():
    core = QuadFlightBatch("quad_obstacle", 1, sim=EMPTY, seed=TEST)
    core.reset()
    for a, word in (([1.2, 0, 0], "outside [-1, 1]"), ([0, np.inf, 0], "NaN/Inf")):
        with pytest.raises(ValueError, match=r"quad_obstacle: .*" + word.replace("[", r"\[").replace("]", r"\]")):
            core.step(np.array([a]))


def test_a_policy_rate_that_does_not_divide_the_control_rate_is_refused():
    with pytest.raises(ValueError, match="policy_hz=5 does not divide the sim's control_hz=48"):
        waypoint_core(policy_hz=5.0)


@pytest.mark.slow      # one CLI start-up that gets as far as building the sim (~12 s of CPU)
def test_a_quad_task_on_another_sim_is_a_one_line_error(tmp_path):
    proc = run_cli("train", "sim=arm2d", "task=quad_waypoint", "algo=quad_expert", "threads=1",
                   f"hydra.run.dir={tmp_path}/run", cwd=CONF_DIR.parent, timeout=180)
    assert_clean_failure(proc, "task=quad_waypoint runs on sim=quadrotor", "ArmGeometry", "fix")
    assert not (tmp_path / "run").exists()


def test_gymnasium_ids_step_one_env():
    env = gym.make("uwrl/QuadObstacle-v0", sim=EMPTY, seed=TEST)
    obs, info = env.reset()
    assert obs["depth"].shape == (1, 48, 64) and "scene_seed" in info
    obs, r, term, trunc, info = env.step(np.array([0.0, 0.0, 0.0], np.float32))
    assert isinstance(r, float) and {"success", "collision", "min_clearance"} <= set(info)
    env.close()
    env = gym.make("uwrl/QuadWaypoint-v0", sim=EMPTY, seed=TEST)
    obs, _ = env.reset()
    assert obs["rgb"].shape == (3, 96, 128) and obs["state"].shape == (8,)
    env.close()


@pytest.mark.parametrize("task", ["quad_waypoint", "quad_obstacle"])
def test_the_expert_crosses_a_forest_without_touching_a_trunk(task):
    """Scene seed TEST + 0 of the test split, a 16 m forest at the full density: the expert's path keeps
    the inflation (0.31 m) but for the pursuit's corner cutting, and gets through on either task."""
    sim = {"scene": {"length": 16.0, "texture": False}, "camera": {"width": 64, "height": 48}}
    core = QuadFlightBatch(task, 1, sim=sim, seed=TEST)
    obs = core.reset()
    expert = QuadExpert(QuadExpertConfig(), core)
    assert len(core.sims[0].scene.footprints()["circles"]) > 10
    for _ in range(40 * int(core.s.policy_hz)):
        a, _ = expert.act_greedy(obs)
        assert core.action_space.contains(a[0].numpy())
        obs, r, term, trunc, info = core.step(a.numpy())
        if term[0] or trunc[0]:
            break
    assert info["success"][0] and not info["collision"][0]
    assert info["min_clearance"][0] > 0.05


def test_expert_blocked_cells_keep_the_inflation_from_every_footprint():
    """Every free planning cell lies at least the inflation from the nearest trunk surface (exact
    distances from the footprints), and the cost-to-goal falls toward the north line."""
    from uwrl.algos.quad_expert import ScenePlan

    scene = generate_quad_scene({"length": 12.0, "texture": False}, TEST)
    plan = ScenePlan(scene, QuadExpertConfig())
    R, C = plan.cost.shape
    N = plan.north0 + np.arange(R)[:, None] * plan.cfg.cell
    E = plan.east0 + np.arange(C)[None, :] * plan.cfg.cell
    circ = scene.footprints()["circles"]
    gap = np.min([np.hypot(N - n, E - e) - r for n, e, r in circ], axis=0)
    assert gap[~plan.blocked].min() >= 0.31 - 1e-9
    assert not np.broadcast_to(np.abs(E) > 8.0 - 0.31, plan.blocked.shape)[~plan.blocked].any()   # edges: walls
    path = plan.path(0.0, 0.0)
    assert path[-1, 0] > 12.0 and np.isfinite(plan.cost).all()


@pytest.mark.slow      # tests/test_train.py smoke-runs both in the fast suite; this adds the quad metrics' checks
def test_both_experiments_smoke_run_and_report_the_flight_metrics(train_tiny):
    import json

    rates = {}
    for exp in ("quad_expert", "quad_straight"):
        final, run_dir = train_tiny(exp)
        metrics = json.loads((run_dir / "metrics.json").read_text())
        assert {"eval/collision_free_distance", "eval/distance_made_good", "eval/mean_speed", "eval/min_clearance",
                "eval/collision_rate"} <= set(metrics)
        assert metrics["task"]["task"] == "quad_waypoint" and metrics["task"]["max_steps"] == 24
        rates[exp] = final["eval/success_rate"]
    assert rates["quad_expert"] == 1.0                  # 4 tiny forests, all crossed


def test_a_scene_narrower_than_the_expert_corridor_is_refused():
    core = QuadFlightBatch("quad_waypoint", 1, sim={"scene": {"length": 6.0, "min_gap": 0.5, "texture": False}},
                           seed=TEST)
    with pytest.raises(ValueError, match=r"min_gap=0.5 m is narrower than the expert's corridor 2 x inflation = 0.62 m"):
        QuadExpert(QuadExpertConfig(), core)


def test_evaluation_scores_waypoints_against_the_expert_at_the_states_visited():
    """trainer.reference: the expert scored against itself is 0 exactly; straight ahead is not, by the
    squared gap between its 1.5 m-ahead waypoint and the expert's; and the kept episode's frames carry
    the waypoint drawn where it projects (1.5 m ahead at the camera's height less its 4 cm mount)."""
    from conftest import TINY_QUAD, compose_cfg
    from uwrl.build import make_algo, make_env
    from uwrl.train.evaluate import run_episodes

    def evaluate(exp):
        cfg = compose_cfg([f"exp={exp}", *TINY_QUAD, "trainer.reference=quad_expert", "threads=1"])
        algo = make_algo(cfg, make_env(cfg, 1, seed=0))
        return run_episodes(cfg, algo.act_greedy, 2, "val", keep=1)

    expert, straight = evaluate("quad_expert"), evaluate("quad_straight")
    assert expert["metrics"]["reference_sq_error"] == 0.0
    m = straight["metrics"]
    assert m["reference_sq_error"] > 0.01
    assert m["reference_sq_error"] == pytest.approx(m["reference_sq_error_xyz"] + m["reference_sq_error_quaternion"])
    ep = straight["episodes"][0]
    assert len(ep["state"]) == len(ep["pose"]) and ep["state"][0].shape == (8,)    # speed, altitude ... for replay
    drawn = [im for im in ep["images"] if any(k.endswith("/actions") for k in im)]
    assert len(drawn) == len(ep["action"])
    first = next(v for k, v in drawn[0].items() if k.endswith("/actions"))
    frame = ep["frames"][0]
    diff = np.abs(first.astype(int) - frame.astype(int)).sum(-1) > 0
    rows, cols = np.nonzero(diff)
    cx, cy, fx = 63.5, 47.5, 64.0                              # 128x96, hfov 90 deg
    assert abs(np.median(cols) - cx) <= 2 and abs(np.median(rows) - (cy + fx * 0.0397 / 1.5)) <= 3


def test_a_depth_net_in_the_obstacle_loop_reads_rgb_and_its_map_is_min_pooled_to_the_tasks_depth():
    """task.observation=both adds the camera's RGB; the observer's 128x96 prediction takes the place of
    the 64x48 depth, min-pooled as the task pools its ground truth (which moves to depth_gt)."""
    import torch

    from uwrl.envs.perceived import PerceivedCore
    from uwrl.perception.observe import PerceptionObserver

    class Near(torch.nn.Module):             # a stand-in model: depth = 1 + the pixel's red value / 255
        output_kind = "depth"

        def forward(self, x):
            return 1.0 + x[:, :1].float() / 255.0

    core = QuadFlightBatch("quad_obstacle", 1, QuadObstacleSettings(observation="both"), sim=EMPTY, seed=TEST)
    obs = core.reset()
    assert obs["rgb"].shape == (1, 3, 96, 128) and obs["depth"].shape == (1, 1, 48, 64)
    perceived = PerceivedCore(core, PerceptionObserver(Near(), in_key="rgb", out_key="depth", max_depth=20.0))
    assert perceived.observation_space["depth"].shape == (1, 48, 64)
    out = perceived.reset()
    red = 1.0 + out["rgb"][0, 0].astype(np.float32) / 255.0
    want = red.reshape(48, 2, 64, 2).min(axis=(1, 3))
    assert np.allclose(out["depth"][0, 0], want, atol=1e-6) and np.array_equal(out["depth_gt"], core._depth)
    with pytest.raises(ValueError, match="renders depth only"):
        QuadFlightBatch("quad_obstacle", 1, QuadObstacleSettings(observation="both"),
                        sim={**EMPTY, "renderer": "raycast"}, seed=TEST)
