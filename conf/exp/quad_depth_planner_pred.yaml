# @package _global_
# The fan planner on predicted depth: RGB -> the supervised depth net (quad_depth's newest finished
# run, in the observation path: the planner's depth is its prediction, the simulator's is kept as
# depth_gt) -> the fan planner -> the controller, on the same 50 forest test scenes.
defaults:
  - quad_depth_planner
  - override /perception: supervised_depth
  - _self_

perception:
  checkpoint: latest:quad_depth
