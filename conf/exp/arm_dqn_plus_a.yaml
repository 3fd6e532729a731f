# @package _global_
# uwrl's pixel DQN for seed 002 agent A (table 3), built for sample efficiency: the task of
# arm_dqn_a unchanged (noise 0, fixed target, the seed's sign reward and its rules), the learner
# changed: 5-step returns (Sutton & Barto 2018 §7.1), DrQ's random shift of the sampled frames
# (pad 4 px, Kostrikov et al. 2020), the small CoordConv CNN for the arm's flat shapes
# (arm_cnn_s4), fp32 (bf16 is 3.6-6x slower on CPUs without bf16 units), and a short discount.
# The discount is the learner's, not the task's: under the seed's sign reward (+1 per step closer,
# -1 farther, nothing on success) an agent next to the target earns more by retreating in one big
# move and re-approaching in small ones than by finishing (+1, then the episode ends). Joint 0
# swings the hand up to 0.2 m per action (2.0 m of arm), joint 2 0.05 m (its 0.5 m link,
# conf/sim/arm2d.yaml), so one retreat buys about four approach steps: the loop is worth
# (-1 + g + g^2 + g^3 + g^4) / (1 - g^5) = 5.1 for g = 0.9, 0.93 for g = 0.7, 0.33 for g = 0.6,
# against 1 for finishing (estimate: one cycle shape). g = 0.6 makes reaching the better choice
# by a margin; g = 0.99 (arm_dqn_a's) makes farming it.
defaults:
  - arm_dqn_a
  - _self_

algo:
  network: arm_cnn_s4
  double: true
  dueling: true
  n_step: 5
  augment: shift
  shift_pad: 4             # px at 84x84 (DrQ's setting)
  gamma: 0.6               # see above: finishing beats farming the sign reward
  lr: 2.5e-4               # Mnih et al. 2015's rate: a ~15 k-update budget
  batch_size: 32
  buffer_size: 64000       # every transition of the run
  learning_starts: 2000
  updates_per_frame: 0.25
  target_update: hard
  target_update_every: 500
  eps_start: 1.0
  eps_end: 0.05
  eps_frames: 20000
  bf16: false
  channels_last: false
trainer:
  total_frames: 64000      # wall time per run: docs/results.md
  eval_every_frames: 16000
  checkpoint_every_frames: 100000
