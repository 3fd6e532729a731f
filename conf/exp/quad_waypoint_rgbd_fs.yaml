# @package _global_
# quad_waypoint with the frame-stacked WPNet (quad_wpnet_rgbd_fs's newest finished run: RGB-D of the
# last 3 policy steps, 0.25 s apart) on the depth net's prediction.
defaults:
  - quad_waypoint
  - _self_

algo:
  checkpoint: latest:quad_wpnet_rgbd_fs
  frame_gap: 1          # policy steps (4 Hz) between stacked frames: the training stacks' 0.25 s
