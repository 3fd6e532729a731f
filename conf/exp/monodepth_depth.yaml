# @package _global_
# Seed 000's comparison: a MonoDepth-style baseline (Godard et al. 2017: left-right consistency,
# trained on stereo pairs, depth f*B/d metric, never rescaled) with GeoNet's encoder, dataset,
# optimiser (Adam 1e-4), batch 4, image size and training budget.
# Budget: GeoNet's (geonet_depth), 800 steps x 4 at threads=1. One step (fp32, batch 4 stereo pairs,
# 416x128) timed on this machine (2 cores shared with other runs, load ~5): 1.8 s at 1 thread,
# 2.8-16 s at 2 threads (OpenMP threads spinning against the other jobs), 1.3 s with
# trainer.bf16=true: ~25 min of training + ~4 min of validation and test = ~29 min (<= 45).
defaults:
  - override /perception: monodepth
  - override /algo: perception
  - override /trainer: perception
  - override /dataset: underwater_small

exp_name: monodepth_depth
threads: 1
perception:
  height: 128
  width: 416
  lr: 1.0e-4
  batch_size: 4
trainer:
  total_steps: 800
  epochs: 0
  val_every_steps: 200
  val_images: 100       # evenly spaced val frames per validation
