# @package _global_
# d3qn_simdepth (seed 000's CtrlNet, every learning setting unchanged) on the analytic depth
# renderer (sim.renderer=raycast, uwrl/sim/raycast.py: the same depth as PyBullet's to < 1 mm
# median, ~50x faster) with a budget of about 90 minutes on one thread of this 2-core machine
# (issue "A batched depth and range renderer"). Only depth is observed: the raycast renderer draws
# no RGB. The frames are sized from a measured 6-8 frames/s with learning on (0.25 CtrlNet updates
# per frame take ~92 % of the wall) beside one other training: 32 000 frames; epsilon decays over
# the first half of them, as in d3qn_simdepth.
defaults:
  - d3qn_simdepth
  - _self_

sim:
  renderer: raycast
task:
  observation: depth
algo:
  eps_frames: 16000
trainer:
  total_frames: 32000
  eval_every_frames: 8000
  checkpoint_every_frames: 8000
