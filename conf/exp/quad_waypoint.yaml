# @package _global_
# Seed 003 end to end (DESIGN.md §4): RGB -> the supervised depth net (quad_depth's newest finished
# run, in the observation path: the policy's depth is its prediction) -> WPNet on RGB-D
# (quad_wpnet_rgbd's newest finished run, trained on ground-truth depth) -> the controller, on the
# same 50 forest test scenes.
defaults:
  - quad_waypoint_gtdepth
  - override /perception: supervised_depth
  - _self_

perception:
  checkpoint: latest:quad_depth
