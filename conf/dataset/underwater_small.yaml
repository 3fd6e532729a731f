# The default dataset of the depth / transmission experiments (seeds 000, 001, 003): the underwater
# backend's 416x128 camera (hfov 80 deg) with a stereo twin 0.12 m to starboard, three water types
# (clear coastal, turbid oceanic, harbour) cycled over the sequences, scenes split by seed range.
# 24 train / 4 val / 8 test scenes x 2 sequences x 50 frames at 5 Hz (10 s each, ~0.1 m between
# frames at the 0.5 m/s cruise) = 2400 / 400 / 800 frames.
# Recording: see `make dataset DATASET=underwater_small` (the manifest states time and size).
defaults:
  - /schema/dataset/underwater@_here_
  - _self_

name: underwater_small
simulator: underwater
sim:
  camera: {width: 416, height: 128, hfov_deg: 80.0, far: 30.0}
  control_hz: 20.0
  physics_hz: 240.0
water_types: [coastal_1C, jerlov_III, turbid_harbour]
train_scenes: 24
val_scenes: 4
test_scenes: 8
scene_offset: 0
sequences_per_scene: 2
frames_per_sequence: 50
rate_hz: 5.0
warmup_s: 1.0
baseline: 0.12
seed: 0
image_encoding: png
distance_encoding: png16
chunk_kb: 1024
min_depth: 0.1
max_depth: 20.0
