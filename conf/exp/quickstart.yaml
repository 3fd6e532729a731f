# @package _global_
# The default experiment of `make train`: agent A of seed 002 on a small budget that visibly
# learns within five minutes on a laptop CPU (success rate rises from ~0), with uwrl's
# potential reward (see arm_dqn_a_potential).
defaults:
  - override /sim: arm2d
  - override /task: arm_reach
  - override /algo: dqn
  - override /trainer: offpolicy

exp_name: quickstart
task:
  dtheta: 0.1
  success_radius: 0.15
  noise_std: 0.0
  target_speed: 0.0
  max_steps: 100
  reward: potential        # uwrl's fix of the seed's farmable sign reward
  reward_scale: 0.1
  success_bonus: 10.0
algo:
  learning_starts: 2000
  eps_frames: 20000
  buffer_size: 30000
  updates_per_frame: 0.25
  bf16: true
  channels_last: true
trainer:
  total_frames: 40000
  eval_every_frames: 5000
  eval_episodes: 50
  final_eval_episodes: 100
  checkpoint_every_frames: 20000
