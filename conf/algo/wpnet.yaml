# Seed 003's closed loop: a trained WPNet's waypoint each 0.25 s (uwrl/algos/wpnet_policy.py).
# checkpoint: a WPNet model.pt, latest (the newest quad_wpnet_rgbd run) or latest:<exp>.
defaults:
  - /schema/algo/wpnet@_here_
  - _self_
