# A few frames at 64x32 for tests and smoke runs: 2 water types, 2 / 1 / 1 scenes x 2 sequences x
# 4 frames at 5 Hz, small chunks (several per file, so truncation can be tested).
defaults:
  - /schema/dataset/underwater@_here_
  - _self_

name: tiny
simulator: underwater
sim:
  camera: {width: 64, height: 32, hfov_deg: 80.0, far: 30.0}
water_types: [coastal_1C, turbid_harbour]
train_scenes: 2
val_scenes: 1
test_scenes: 1
sequences_per_scene: 2
frames_per_sequence: 4
rate_hz: 5.0
warmup_s: 0.4
baseline: 0.12
seed: 0
chunk_kb: 32
min_depth: 0.1
max_depth: 20.0
