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

# Budget (issue 16 §11: runs <= 45 min on the 2-core machine): the seed's 30 epochs [S L122] are 36 000
# steps of 16 on quad_forest's 19.2 k training frames, ~18 h here. A 40-step probe (fp32, batch 16,
# 128x96 RGB-D, 1 thread, frame decoding included) ran 0.6 s a step at a load of ~3 on the 2 cores
# (2026-12-18), so 4000 steps = 64 k samples (3.3 epochs) ~ 27-40 min; the seed's schedule is
# trainer.epochs=30 trainer.total_steps=0.
threads: 1
perception:
  input: rgbd
trainer:
  total_steps: 4000
  epochs: 0
  val_every_steps: 400
  val_images: 400       # evenly spaced val frames per validation (of 3.2 k)
  examples: 8
