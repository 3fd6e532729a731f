# @package _global_
# WPNet on RGB-D of 3 frames 0.25 s apart stacked on the channels (12; the seed's Fig. 3, which its
# GPU could not train [S L94]): quad_wpnet_rgbd with input=rgbd_fs. A frame before a sequence's start
# repeats the oldest one that exists, as the policy fills its stack at an episode's start.
defaults:
  - quad_wpnet_rgbd
  - _self_

perception:
  input: rgbd_fs
  frames: 3
  frame_gap: 2          # dataset frames (8 Hz) between stacked ones: 0.25 s, the policy's 4 Hz step
