# @package _global_
# WPNet on depth alone (Table 1's one-channel first convolution; the seed's first column:
# MSE 1.89e5 against RGB-D's 0.38e5 [S L194-195]): quad_wpnet_rgbd with input=depth.
defaults:
  - quad_wpnet_rgbd
  - _self_

perception:
  input: depth
