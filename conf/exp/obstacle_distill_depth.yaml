# @package _global_
# Depth student: the task's depth map alone (416x128, m), distilled by DAgger from the privileged
# wavefront expert (conf/shared/obstacle_distill.yaml has the method). Method choices:
#   - sim.renderer=raycast: the analytic depth renderer (uwrl/sim/raycast.py; depth, range and ids,
#     the same geometry as PyBullet's getCameraImage to ~1-3 % of a radius, ~50x faster), so labelling and
#     rendering leave most of the 30 min to the student's updates;
#   - input: inverse depth 1 m / (d + 1 m) (algo.network=obstacle_cnn_invdepth), not d / 30 m, which
#     puts the 0.5-5 m that matter into 0.017-0.17 of the input;
#   - one frame, no velocity: the task stacks no frames; the expert's labels also depend on the
#     vehicle's velocity (0.4 s to settle a yaw-rate step), which the student must read off the image;
#   - obstacle_cnn (2x2 pool + four stride-2 convolutions) instead of CtrlNet: 3x cheaper updates.
# Budget sized for <= 30 min on one thread, labelling included, on the 2-core machine shared at load
# 6-12: ~25 frames/s while the expert drives before the first update, 6-11 with the updates (the
# expert's labels cost 6.5-10 ms a frame, 5-7 % of the wall); measured figures: docs/results.md.
defaults:
  - /shared/obstacle_distill

sim:
  renderer: raycast
task:
  observation: depth
algo:
  network: obstacle_cnn_invdepth
  buffer_size: 8000        # every labelled frame of the run (float32 416x128: 1.7 GB when full)
  updates_per_frame: 0.1   # 64-frame batches: each labelled frame is drawn ~6 times
  beta_frames: 7000
trainer:
  total_frames: 7000
  eval_every_frames: 7000
  checkpoint_every_frames: 7000
  save_buffer: false       # gigabytes of depth frames; a resume refills
