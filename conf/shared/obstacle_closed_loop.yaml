# @package _global_
# The closed-loop obstacle task every obstacle experiment is measured on (issue 5): seed 000's
# set-up in uwrl/UnderwaterObstacle-v0. Included by the experiments (not one itself).
#   - BlueROV2 Heavy in the obstacle field (30 m x 30 m, density 10 obstacles / 100 m^2 + 2 walls,
#     1 m minimum gap), start at (0, 0), the field's north edge 15 m ahead;
#   - control at 10 Hz (physics 240 Hz), 300 steps = 30 s (15 m at 0.6 m/s takes 25 s);
#   - camera 416x128 (the seed's CtrlNet input), water coastal_1C; the observation carries
#     RGB and the simulator's depth, so every pipeline, its ground truth and its prediction
#     are recorded side by side;
#   - reward v cos(omega) dT, -5 and the end on a collision (seed 000).
# Density 10 (not the scene's default 2.2) so that going straight ahead stops at ~5 m on average:
# at the default density it crosses ~60 % of the fields and "twice straight ahead" cannot exist.
defaults:
  - override /sim: underwater
  - override /task: underwater_obstacle

sim:
  control_hz: 10.0
  physics_hz: 240.0
  water: coastal_1C
  scene:
    density: 10.0
task:
  observation: both
  action_mode: discrete
  max_steps: 300
  reward_velocity: measured
  collision_penalty: -5.0
