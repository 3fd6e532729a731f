# @package _global_
# Teacher-student distillation on seed 002's arm task (issue 14): the privileged shortest-path
# planner (algo=arm_planner) labels every observation the student visits with its steps to the
# goal after each action; the student (algo=dagger) sees only the task's 84x84 luma frames and
# acts greedily.
# Included by conf/exp/arm_distill_{a,b,c}.yaml (not an experiment itself), which fix the task.
defaults:
  - override /sim: arm2d
  - override /task: arm_reach
  - override /algo: dagger
  - override /trainer: distill

threads: 1
task:                      # the seed's task settings, unchanged (the variant files set noise and motion)
  dtheta: 0.1              # rad per action
  success_radius: 0.15     # m, either end effector
  max_steps: 100
  frame_stack: 4
  image_size: 84
  reward: sign             # the seed's reward and its "summed reward < -1 ends the episode" rule
  success_bonus: 0.0
algo:
  expert: arm_planner
  network: arm_cnn_s4      # stride-4 CoordConv CNN at the native 84x84 (~4x cheaper per update than arm_cnn)
  hidden: 256
  frames: 1                # the newest frame: the labels are a function of the current state
  label: cost              # every move labelled by the planner's steps to the goal after it ...
  temperature: 1.0         # ... softmax(-steps / 1): a move one step worse weighs 1/e of the best
  monotone: true           # ... planned along paths that never step farther wherever one exists (85 % of
                           #   starts; the true credit elsewhere): labels the frame alone explains, and a
                           #   consistent plan (followed exactly: 0.98 success; lowest_credit's 0.86)
  aux_weight: 0.5          # plus a read-out of the end effectors and target from the torso (0.1 m units)
  lr: 2.0e-3
  lr_end: 1.0e-4           # linear decay over the run, so the final student is not a noisy iterate
  lr_decay_frames: 480000
  batch_size: 128
  buffer_size: 480000      # every labelled frame of the run (uint8, ~3.4 GB)
  learning_starts: 2000
  updates_per_frame: 0.06
  beta_start: 1.0
  beta_end: 0.0
  beta_frames: 60000
trainer:
  total_frames: 480000     # sized for <= 30 min on one thread; measured figures: docs/results.md
  num_envs: 256
  frames_per_batch: 256
  eval_every_frames: 160000
  eval_episodes: 50
  final_eval_episodes: 100
  checkpoint_every_frames: 160000
