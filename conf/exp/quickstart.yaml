# @package _global_
# The default experiment of `make train`: agent A of seed 002 (ideal: no image noise, target fixed)
# distilled from the privileged shortest-path planner into a pixel student (algo=dagger, as
# arm_distill_a) on a budget of a few minutes on one CPU thread: the stride-4 CoordConv student
# (arm_cnn_s4), 128 arms at once, few large updates per frame (batch 128, lr 2e-3), a short beta
# schedule, one short validation. The task is the seed's, unchanged (printed with the result).
# Sized for a few minutes on one CPU thread; its wall time and success: docs/results.md.
defaults:
  - arm_distill_a

algo:
  network: arm_cnn_s4      # ~4x faster per update than arm_cnn on one thread (58 against 220 ms at batch 64)
  label: set               # the optimal set, a constant lr, no privileged-state read-out: what a few
  aux_weight: 0.0          #   minutes buy best (docs/results.md)
  lr_decay_frames: 0
  buffer_size: 100000
  lr: 2.0e-3
  batch_size: 128
  learning_starts: 1000
  updates_per_frame: 0.07
  beta_frames: 10000       # frames over which the expert's share falls from 1 to 0
trainer:
  total_frames: 28000
  num_envs: 128
  frames_per_batch: 128
  eval_every_frames: 28000 # one validation, at the end
  eval_episodes: 30        # validation; the final test evaluation keeps 100 episodes
  checkpoint_every_frames: 100000
