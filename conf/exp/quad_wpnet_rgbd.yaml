# @package _global_
# Seed 003's WPNet on RGB-D (Table 1: two parallel conv + linear branches, xyz and quaternion;
# issue 16 §5), trained on the forest waypoint dataset's frames with ground-truth depth (the seed
# trains its modules apart), the map expert's waypoint 1.5 m ahead as the label. Loss Eq. 5 (the
# two branches' MSEs summed); Adam 1e-3, weight decay 1e-6, batch 16 [S L122] (perception=wpnet's
# defaults). Scored on the test split: loss, position RMSE, yaw error and the straight-ahead label's loss.
defaults:
  - override /perception: wpnet
  - override /algo: perception
  - override /dataset: quad_forest

# Budget: the seed's 30 epochs [S L122] = 36 000 steps of 16 on quad_forest's 19.2 k training frames.
# One step (fp32, batch 16, 128x96 RGB-D, 1 thread) took 1.15 s + 0.7 s of frame decoding on the
# 2-core machine at a load average of 7.9 (2026-12-17): ~18 h here, so a CPU run sets a smaller
# trainer.epochs (1 epoch: ~40 min at that load) and says so beside its figures.
threads: 1
perception:
  input: rgbd
trainer:
  total_steps: 0
  epochs: 30
  val_every_steps: 400
  val_images: 400       # evenly spaced val frames per validation (of 3.2 k)
  examples: 8
