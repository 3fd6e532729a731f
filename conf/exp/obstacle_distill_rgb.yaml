# @package _global_
# RGB student: the task's underwater RGB image alone (416x128x3, water coastal_1C), distilled by
# DAgger from the privileged wavefront expert (conf/shared/obstacle_distill.yaml has the method).
# PyBullet renders it (sim.renderer=pybullet: raycast has no RGB): ~0.12 s a frame with the water's
# image formation at load 6 on the 2-core machine, 17x the depth student's raycast frame, so the
# same 30 min hold fewer frames; the network is the depth student's obstacle_cnn on the image in [0, 1].
# Budget: ~15 min on one thread at load ~11 on the 2-core machine (a 50-episode test costs ~45 min
# more there); measured figures: docs/results.md.
defaults:
  - /shared/obstacle_distill

task:
  observation: rgb
algo:
  network: obstacle_cnn
  buffer_size: 4000        # every labelled frame of the run (uint8 3x416x128: 0.6 GB when full)
  learning_starts: 1000
  updates_per_frame: 0.1
  beta_frames: 1500
trainer:
  total_frames: 3000
  eval_every_frames: 3000
  eval_episodes: 3         # validation scenes: each costs ~1 min of rendering
  checkpoint_every_frames: 3000
  save_buffer: false
