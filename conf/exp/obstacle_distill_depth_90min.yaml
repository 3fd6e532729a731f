# @package _global_
# obstacle_distill_depth (the DAgger depth student on the raycast renderer, every method setting
# unchanged) with a budget of about 90 minutes on one thread of this 2-core machine instead of 30
# (issue "A batched depth and range renderer"). Frames sized from a measured 25-30 frames/s with the
# updates on (~82 % of the wall) beside one other training: 120 000 frames, the expert's share
# annealed over all of them as in the 7 000-frame run. The labelled frames no longer all fit: the
# ring keeps the newest 30 000 (6.4 GB as float32 416x128), each drawn ~6 times as before.
defaults:
  - obstacle_distill_depth
  - _self_

algo:
  buffer_size: 30000
  beta_frames: 120000
trainer:
  total_frames: 120000
  eval_every_frames: 20000
  checkpoint_every_frames: 20000
