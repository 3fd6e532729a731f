# @package _global_
# Seed 002, agent B (table 3) with arm_dqn_plus_a's learner: image noise (Gaussian, sigma 20 grey
# levels), target fixed; every task setting as in arm_dqn_b.
defaults:
  - arm_dqn_plus_a
  - _self_

task:
  noise_std: 20.0          # grey levels
