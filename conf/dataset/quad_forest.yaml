# The waypoint dataset of seed 003 in the forest (issue 16 §4): the privileged map expert flown 1.5 m up at
# 1.5 m/s with Ornstein-Uhlenbeck setpoint noise (0.3 m, DART), its clean waypoint (the path point 1.5 m
# ahead in the yaw frame + the relative-yaw quaternion) as the label of each frame; 8 Hz (every 6th 48 Hz
# control step), the 128x96 RGB + depth camera. 48 / 8 / 12 scenes x 4 sequences x 100 frames (12.5 s after
# 1 s of flight) = 19.2 / 3.2 / 4.8 k frames (the seed had 45 k). Recording: docs/quadrotor.md.
defaults:
  - /schema/dataset/quadrotor@_here_
  - _self_

name: quad_forest
simulator: quadrotor
sim:
  scene: {kind: forest}
train_scenes: 48
val_scenes: 8
test_scenes: 12
scene_offset: 0
sequences_per_scene: 4
frames_per_sequence: 100
rate_hz: 8.0
warmup_s: 1.0
seed: 0
image_encoding: png
distance_encoding: png16
chunk_kb: 1024
min_depth: 0.1
max_depth: 20.0           # m, the forest depth table's cap (issue 16 §11) and the camera's far plane
