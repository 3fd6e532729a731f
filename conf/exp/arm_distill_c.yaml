# @package _global_
# Seed 002, agent C (image noise and a target moving 0.01 m per step): a pixel student distilled
# from the privileged planner by DAgger (conf/shared/arm_distill.yaml has the method's settings).
defaults:
  - /shared/arm_distill

task:                      # the seed's task settings of agent C (with the shared ones: dtheta 0.1 rad,
  noise_std: 20.0           #   success radius 0.15 m, 100 steps, 84x84x4 frames, sign reward)
  target_speed: 0.01         # m per step
algo:
  expert_settings:
    replan_distance: 0.05  # m the target drifts before the planner's field is redone (about every 5
                           #   steps); every step would cost ~30 ms per arm and step (measured: 1.9 ms
                           #   per frame for agent A, one field per ~15-step episode): most of 30 min
  buffer_size: 200000
  lr_decay_frames: 200000
trainer:
  total_frames: 200000     # 15-16 min measured (docs/results.md); re-planning the moving target is 42 % of it
  eval_every_frames: 50000
  checkpoint_every_frames: 100000
