# @package _global_
# quad_depth on the indoor corridor dataset (24 x 4 x 3 m, boxes and pillars): the depth table's
# indoor row (issue 16 §11: cap 10 m, the dataset's max_depth; the seed's NYUv2 is indoor).
defaults:
  - quad_depth
  - override /dataset: quad_indoor
  - _self_
