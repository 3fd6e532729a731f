# @package _global_
# uwrl's variant of seed 002 agent A (table 3) with arm_dqn_plus_a's learner: the potential
# reward and a success bonus instead of the seed's farmable sign reward, and the seed's "summed
# reward below -1 ends the episode" rule off (a potential reward's small retreats would end it).
# Not the seed's task: its own row.
defaults:
  - arm_dqn_plus_a
  - _self_

task:
  reward: potential        # pays progress: (d_prev - d) / reward_scale (see arm_reach.py)
  reward_scale: 0.1        # m of progress worth a reward of 1
  success_bonus: 10.0
  early_end: false
algo:
  gamma: 0.99              # progress paid per step sums to zero over a loop only undiscounted: no short discount here
