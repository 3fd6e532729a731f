# @package _global_
# Seed 002, agent C (table 3) with arm_dqn_plus_a's learner: image noise and a moving target
# (0.01 m per step, drifting direction); every task setting as in arm_dqn_c.
defaults:
  - arm_dqn_plus_b
  - _self_

task:
  target_speed: 0.01       # m per step
