# A few frames of the forest waypoint dataset for tests and smoke runs: 12 m forests (quad_forest's
# density and trunks), 2 / 1 / 1 scenes x 2 sequences x 6 frames at 8 Hz after 0.25 s of flight, the
# 128x96 camera, small chunks.
defaults:
  - /schema/dataset/quadrotor@_here_
  - _self_

name: quad_tiny
simulator: quadrotor
sim:
  scene: {kind: forest, length: 12.0}
train_scenes: 2
val_scenes: 1
test_scenes: 1
sequences_per_scene: 2
frames_per_sequence: 6
rate_hz: 8.0
warmup_s: 0.25
seed: 0
chunk_kb: 64
min_depth: 0.1
max_depth: 20.0
