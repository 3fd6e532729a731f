# @package _global_
# Seed 003's supervised depth net (DenseDepth-style, residual blocks in the skip connections, loss
# 0.1 L1 + gradient + DSSIM [S L44-78]; uwrl's ResNet18 encoder from scratch, issue 16 §5) at the
# quadrotor camera's 128x96 on the forest waypoint dataset's ground-truth depth; Adam 1e-4, batch 4
# [S L143]. Metric, scored without scaling on the test split, depth capped at the dataset's 20 m
# (the camera's far plane). Its model.pt is the depth net of the quad_waypoint* closed loops
# (perception.checkpoint=latest:quad_depth).
defaults:
  - override /perception: supervised_depth
  - override /algo: perception
  - override /dataset: quad_forest

# Budget (issue 16 §11: runs <= 45 min on the 2-core machine): 40 steps of this experiment on quad_tiny's
# 128x96 frames took 0.6 s of CPU a step at 1 thread (2026-12-17, load average 5 from other jobs: 4 s of
# wall a step there), so 3000 steps x 4 = 12 k frames (0.63 of an epoch of 19.2 k) ~ 30 min of one idle
# core, + 3 validations of 200 frames and 1200 evenly spaced test frames (of 4.8 k) ~ 5 min.
threads: 1
perception:
  height: 96
  width: 128
  max_depth: 20.0       # m, the net regresses depth / 20: the camera's far plane (issue 16 §1)
  lr: 1.0e-4
  batch_size: 4
trainer:
  total_steps: 3000
  epochs: 0
  val_every_steps: 1000
  val_images: 200       # evenly spaced val frames per validation (of 3.2 k)
  test_images: 1200     # evenly spaced test frames scored at the end (of 4.8 k)
