# @package _global_
# The forest world and episodes every seed-003 row is measured on (issue 16 §1, §3), whichever action
# interface flies it: included by conf/shared/quad_forest_closed_loop.yaml (the waypoint task) and by
# the quad_obstacle experiments (velocity commands), so both meet the same scenes and starts.
#   - cf2x airframe, physics 240 Hz, control 48 Hz (gym-pybullet-drones), camera 128x96, hfov 90 deg,
#     far 20 m;
#   - forest 40 x 16 m, trunks r 0.15-0.4 m at 15 per 100 m^2, gaps >= 1.2 m (issue 16 §1);
#   - start on the south edge, east +-5 m, heading +-30 deg, 1.5 m up; success = the north line 40 m
#     ahead; the end on collision or escape; 40 s (issue 16 §3);
#   - 50 test scenes (trainer=evaluate: the test split); at every state a row visits, its action is
#     compared with the map expert's there (eval/reference_sq_error: m^2 + the quaternion's, seed 003's Eq. 5).
defaults:
  - override /sim: quadrotor

sim:
  airframe: cf2x
  physics_hz: 240.0
  control_hz: 48.0
  scene:                    # uwrl/sim/quad_scenes.py QuadSceneConfig (issue 16 §1)
    kind: forest
    length: 40.0            # m north: the north line is the goal
    width: 16.0             # m east
    trunk_radius: [0.15, 0.4]
    density: 15.0           # trunks per 100 m^2
    min_gap: 1.2            # m between trunk surfaces
    start_clear: 3.0        # m of the south edge without trunks
    texture: true
task:
  time_limit: 40.0
  start_east: 5.0
  start_yaw_deg: 30.0
  altitude: 1.5
  collision_penalty: -10.0
trainer:
  final_eval_episodes: 50
  reference: quad_expert    # every row's action scored against the map expert's at the states it visits (issue 16 §3)
