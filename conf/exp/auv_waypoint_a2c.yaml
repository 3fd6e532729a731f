# @package _global_
# Seed 004 as published: Girona 500-like AUV, 12-d state, 5 thruster commands, the seed's reward,
# A2C (Stable Baselines' defaults: 5-step rollouts over parallel envs, RMSprop 7e-4) and its
# six-stage (beta, beta_max) curriculum, 1 M frames per stage, 6 M frames in all, bound 4.35 m.
defaults:
  - /scenarios@trainer.scenarios: auv_waypoint_seed
  - override /sim: fossen
  - override /task: underwater_waypoint
  - override /algo: a2c
  - override /trainer: onpolicy

exp_name: auv_waypoint_a2c
task:
  vehicle: girona500
  control_period: 0.1
  physics_hz: 20.0
  max_steps: 200
  bound: 4.35
  waypoint_mode: random
  waypoint_radius: 3.0
trainer:
  total_frames: 6000000
  num_envs: 16
  frames_per_batch: 80          # 5 steps x 16 envs, SB3 A2C's n_steps
  eval_every_frames: 250000
  eval_episodes: 100
  checkpoint_every_frames: 1000000
  curriculum:
    enabled: true
    mode: frames
    frames_per_stage: 1000000   # the seed's six stages, 1 M time steps each
