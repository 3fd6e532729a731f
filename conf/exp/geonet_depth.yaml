# @package _global_
# Seed 000's GeoNet: monocular depth learned from video by view synthesis (ResNet18 hourglass,
# 3 scales, PoseNet, loss 0.8 min-L1 + 0.1 SSIM + 0.1/2^j smoothness over the triplet's two
# source frames), Adam 1e-4, batch 4, 416x128, on the underwater_small train split; scored on
# its test split with per-image median scaling and with the fixed training-split scale.
# Budget, from one training step (fp32, batch 4 triplets, 416x128) timed on this machine (2 cores
# shared with other runs, load ~5): 2.5 s at 1 thread, 4.0 s at 2 threads (OpenMP threads spinning
# against the other jobs; 2.4 s with OMP_WAIT_POLICY=PASSIVE), 1.9 s with trainer.bf16=true. Hence
# threads=1 and 800 steps x 4 (3200 triplets, 1.4 epochs): ~34 min of training + ~6 min of
# validation, scale factor and test = ~40 min (<= 45). MonoDepth (monodepth_depth) gets the same.
defaults:
  - override /perception: geonet
  - override /algo: perception
  - override /trainer: perception
  - override /dataset: underwater_small

exp_name: geonet_depth
threads: 1
perception:
  height: 128
  width: 416
  lr: 1.0e-4
  batch_size: 4
  # zeros outside the source image (SfMLearner's / GeoNet's sampler). With border padding the first
  # full run collapsed: every disparity saturated at 1 (depth = min_depth) by step 200, because
  # warping far out of view resamples the hazy border colour, which matches the water-filled
  # target better than any true depth (photometric 0.001 against 0.008-0.02 for no motion at all);
  # validation ARD froze at 0.389. In a 50-step diagnostic border padding drove the disparity up
  # (0.43 -> 0.63, its spread falling), zeros held it (0.39).
  padding: zeros
  # Depth normalisation in the warp (Wang et al., "Learning Depth from Monocular Videos using Direct
  # Methods", CVPR 2018). The run with zero padding collapsed too (val ARD frozen at 0.389 from step
  # 200; the scale-1 and -2 disparities exactly uniform): the depths all sank to min_depth while the
  # pose's translation shrank with them, the scale drift Wang et al. describe, and the saturated
  # sigmoid then passes no gradient. With the depth divided by its mean the loss sees its shape only.
  normalize_depth: true
  # ... and it collapsed again (scale-1/2 smoothness exactly 0 by step 160): what flattens the depth
  # is the smoothness weight. The photometric error of these hazy frames is ~0.001 (KITTI's ~0.1),
  # so the seed's 0.1/2^j smoothness outweighs it and a saturated, perfectly flat disparity is the
  # optimum. Monodepth2's weight, 1e-3, restores the ratio of the two terms.
  smooth_weight: 0.001
  # It did not help either: by step 90 the scale-2 disparity was flat again and the photometric
  # error was the same at all three scales to 6 digits (0.001985): every scale's depth is flat, so
  # the warp is a plane's and the loss no longer distinguishes depths. Neither did a 3-frame gap
  # (trainer.triplet_gap=3, 100-step diagnostic: the same signature by step 80). These hazy,
  # yaw-heavy sequences give too little depth signal; the stereo-trained MonoDepth baseline does
  # learn (slowly) on the same frames.
  # Open: a dataset with more translation and texture, auto-masking, BatchNorm in train mode at batch 4.
trainer:
  total_steps: 800
  epochs: 0
  val_every_steps: 200
  val_images: 100       # evenly spaced val frames per validation
