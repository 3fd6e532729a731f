# @package _global_
# quad_waypoint with the depth-only WPNet (quad_wpnet_depth's newest finished run) on the depth net's
# prediction.
defaults:
  - quad_waypoint
  - _self_

algo:
  checkpoint: latest:quad_wpnet_depth
