# quad_forest's expert, noise, camera, rate and sizes in the indoor corridor (24 x 4 x 3 m, boxes and
# pillars): 48 / 8 / 12 scenes x 4 sequences x 100 frames = 19.2 / 3.2 / 4.8 k frames. A sequence
# (20 m of flight with its warm-up) starts in the corridor's first 2.75 m. Depth metrics cap at 10 m (the
# indoor depth table's cap, issue 16 §11; the corridor is 24 m long).
defaults:
  - /schema/dataset/quadrotor@_here_
  - _self_

name: quad_indoor
simulator: quadrotor
sim:
  scene: {kind: indoor}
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
max_depth: 10.0
