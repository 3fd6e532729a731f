# @package _global_
# RL fine-tuning of the depth student: DQN on the same task (raycast depth, the student's
# inverse-depth network) starting from the newest finished obstacle_distill_depth run
# (algo.init_from), whose single 256-wide head becomes the advantage stream of a dueling head
# (value output 0: the student's greedy actions at the start). Method choices:
#   - the student drives from the first frame (algo.warmup=policy: no uniform random actions
#     before the first update, which would fill the replay with states and crashes the student
#     never meets) at a constant epsilon 0.05, so the replay holds the states it visits;
#   - lr 3e-5 (the student learned at 1e-3; the seed's D3QN from scratch at 1e-5): small steps,
#     so the first TD targets, whose scale is the return (~6) and not the student's logits, do not
#     wipe out the features before the value stream has taken up the level;
#   - double DQN, hard target copies every 250 updates (the obstacle D3QN's tau 0.001 gives ~5
#     effective backups in a run this size), one update per 4 frames, batch 32, gamma 0.99 (seed 000);
#   - compact replay (each depth frame once, 16 bits): every frame of the run, 1.1 GB.
# Evaluation: the 50 test scenes of make obstacle-table; the student's figure is the bar to beat.
defaults:
  - /shared/obstacle_closed_loop
  - override /algo: dqn

threads: 1
sim:
  renderer: raycast
task:
  observation: depth
  privileged: false
algo:
  init_from: latest:obstacle_distill_depth
  network: obstacle_cnn_invdepth
  obs_key: depth
  hidden: 256              # the student's head width
  dueling: true
  double: true
  gamma: 0.99
  lr: 3.0e-5
  adam_eps: 1.5e-4
  batch_size: 32
  buffer_size: 10000
  replay: compact
  learning_starts: 1000    # frames the student collects before the first update
  warmup: policy
  updates_per_frame: 0.25
  target_update: hard
  target_update_every: 250
  eps_start: 0.05
  eps_end: 0.05
  eps_frames: 1
  loss: smooth_l1
trainer:
  total_frames: 10000
  num_envs: 8
  frames_per_batch: 64
  eval_every_frames: 10000
  eval_episodes: 10        # validation scenes
  final_eval_episodes: 50  # test scenes (DESIGN.md §7), the obstacle table's
  checkpoint_every_frames: 2000
  save_buffer: false       # a gigabyte of depth frames; a resume refills
