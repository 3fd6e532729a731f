# @package _global_
# Seed 003's WPNet (RGB-D, quad_wpnet_rgbd's newest finished run) flying the forest on the simulator's
# ground-truth depth (perception=none: the observation's depth is the camera's), its waypoint each
# 0.25 s to the controller, on the same 50 test scenes as the expert and straight-ahead rows.
defaults:
  - /shared/quad_forest_closed_loop
  - override /algo: wpnet

algo:
  checkpoint: latest:quad_wpnet_rgbd
