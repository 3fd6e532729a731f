# @package _global_
# RGB student: the task's underwater RGB image alone (416x128x3, water coastal_1C), distilled by
# DAgger from the privileged wavefront expert (conf/shared/obstacle_distill.yaml has the method).
# PyBullet renders it (sim.renderer=pybullet: raycast has no RGB), so a frame costs several times a
# depth student's; the network is the depth student's obstacle_cnn on the image scaled to [0, 1].
# Budget sized for <= 30 min on one thread, labelling included; measured figures: docs/results.md.
defaults:
  - /shared/obstacle_distill

task:
  observation: rgb
algo:
  network: obstacle_cnn
  buffer_size: 20000       # every labelled frame of the run (uint8 3x416x128: 3.2 GB when full)
  updates_per_frame: 0.1
  beta_frames: 7000
trainer:
  total_frames: 14000
  eval_every_frames: 7000
  checkpoint_every_frames: 7000
  save_buffer: false
