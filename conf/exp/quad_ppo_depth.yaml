# @package _global_
# Beyond seed 003 (issue 16 §6): PPO flying the forest from the 64x48 depth image and the state (goal
# bearing, altitude error, velocity, yaw rate), velocity and yaw-rate commands at 12 Hz (task=
# quad_obstacle), trained on ground-truth depth (the raycast renderer: the same depth as PyBullet's,
# issue 15, at ~4x the env rate) and scored on the same 50 forest test scenes as the waypoint rows.
# Scored on predicted depth: make eval RUN=<its run> ARGS="--perception supervised_depth".
defaults:
  - /shared/quad_forest
  - override /task: quad_obstacle
  - override /algo: ppo

sim:
  renderer: raycast
  scene:
    texture: false          # raycast renders depth only: textures change no depth
algo:
  network: quad_depth_cnn   # inverse depth (knee 1 m), conv 5x5/2 x16, 3x3/2 x32, 3x3/2 x64 (uwrl/algos/networks.py)
  hidden: [256]
  activation: relu
  epochs: 3
  minibatch_size: 512
  lr: 3.0e-4
  gamma: 0.99               # 12 Hz: a horizon of ~8 s, ~12 m at 1.5 m/s
  entropy_coeff: 0.0
  reward_scale: 0.1
# Budget (issue 16 §11: runs <= 45 min on the 2-core machine): a 6 k-frame probe at 4 epochs ran 79 frames/s
# (two thirds of it learning) at a load of ~3 on the 2 cores; at 3 epochs 200 k frames take ~35 min there.
threads: 1
trainer:
  total_frames: 200000
  num_envs: 16
  frames_per_batch: 2048    # 128 steps (10.7 s) x 16 envs
  eval_every_frames: 50000
  eval_episodes: 16
  checkpoint_every_frames: 50000
