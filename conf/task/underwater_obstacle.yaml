# Underwater obstacle field (seed 000 actions and reward; seed 001's continuous mode by
# action_mode=continuous). Every field: uwrl/envs/underwater_obstacle.py ObstacleSettings.
# Needs sim=underwater: control and physics rates, the camera, the water and the scene come
# from the sim config (control_hz/physics_hz here, when set, must match it).
defaults:
  - /schema/task/underwater_obstacle@_here_
  - _self_
