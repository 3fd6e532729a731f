"""The fan planner on the depth image (``algo=quad_depth_planner``, issue 16 §6): its corridor geometry
against hand-computed distances, its back-projection against a trunk placed by hand, and its flight
where straight ahead collides."""
import math

import numpy as np
import pytest

from uwrl.algos.depth_planner import DepthPlanner, DepthPlannerConfig, free_lengths
from uwrl.envs.quad_flight import QuadFlightBatch, QuadWaypointSettings
from uwrl.sim.quad_scenes import QuadObstacle, QuadScene, generate_quad_scene
from uwrl.splits import split_seed

TEST = split_seed("test")
EMPTY = {"scene": {"density": 0.0, "length": 10.0, "texture": False}}


def trunk_scene(north: float, east: float = 0.0, r: float = 0.15) -> QuadScene:
    base = generate_quad_scene(EMPTY["scene"], TEST)
    return QuadScene([QuadObstacle("trunk", (north, east, -6.0), (2 * r, 2 * r, 12.0)), *base.obstacles], base.config, TEST)


def core_and_planner(start_yaw_deg: float = 0.0, **cfg):
    core = QuadFlightBatch("quad_waypoint", 1, QuadWaypointSettings(start_east=0.0, start_yaw_deg=start_yaw_deg),
                           sim=EMPTY, seed=TEST)
    return core, DepthPlanner(DepthPlannerConfig(**cfg), core)


def test_free_length_is_the_distance_along_the_ray_to_the_first_point_inside_the_corridor():
    fwd, right = np.array([2.0, 5.0, -1.0]), np.array([0.0, 0.3, 0.0])     # the last point is behind
    h = np.radians([0.0, 30.0, -90.0])
    got = free_lengths(fwd, right, h, radius=0.4)
    # 0 deg: (2, 0) on the ray; 30 deg: (2, 0) lies 1.0 m off it, (5, 0.3) 2.24 m off it; -90 deg (left):
    # nothing to the left
    assert got[0] == pytest.approx(2.0)
    assert got[1] == math.inf and got[2] == math.inf
    assert free_lengths(np.array([5.0]), np.array([0.3]), np.radians([3.0]), 0.4)[0] == pytest.approx(
        5.0 * math.cos(math.radians(3.0)) + 0.3 * math.sin(math.radians(3.0)))


def test_points_of_a_trunk_straight_ahead_lie_on_its_near_face():
    core, planner = core_and_planner()
    r = 0.15
    obs = core.reset(scene=trunk_scene(3.0, r=r))
    state = obs["state"][0]
    fwd, right = planner.points(obs["depth"][0, 0].astype(np.float64), state[3], state[4], state[6])
    start = core.pos[0, 0]
    # seen from the drone (north 0) the face is 3 - r ahead, within r to each side; nothing else is in the band
    assert fwd.size > 0
    assert fwd.min() + start == pytest.approx(3.0 - r, abs=0.02)
    assert np.all(np.abs(right) <= r + 0.02) and np.all(fwd + start < 3.0 + 0.02)


def test_an_open_field_gives_the_waypoint_toward_the_goal_clipped_to_the_fan():
    core, planner = core_and_planner(start_yaw_deg=30.0)
    obs = core.reset()
    yaw = core.yaw[0]
    wp = planner.waypoints(obs)[0]
    goal = -yaw                                            # the north line, seen from the heading
    h = planner.headings[np.argmin(np.abs(planner.headings - goal))]
    assert math.atan2(wp[1], wp[0]) == pytest.approx(h, abs=1e-6)
    assert math.hypot(wp[0], wp[1]) == pytest.approx(1.5)
    assert np.linalg.norm(wp[3:]) == pytest.approx(1.0) and 2 * math.atan2(wp[5], wp[6]) == pytest.approx(h)


def test_it_flies_past_a_trunk_that_straight_ahead_hits():
    core, planner = core_and_planner()
    obs = core.reset(scene=trunk_scene(5.0, r=0.3))
    for _ in range(80):                                    # 20 s; a 10 m field takes ~7 s at 1.5 m/s
        obs, _, term, trunc, info = core.step(planner.waypoints(obs))
        if term[0] or trunc[0]:
            break
    assert info["success"][0] and not info["collision"][0]
    assert info["min_clearance"][0] > 0.1


def test_a_fan_wider_than_the_camera_is_refused():
    with pytest.raises(ValueError, match="field of view"):
        core_and_planner(fan_deg=60.0)
