# @package _global_
# Seed 001 in closed loop, no learning: transmission CNN (frozen; the newest finished
# `make train EXP=transmission_cnn`) -> direction of escape -> P controllers on the continuous
# (surge, yaw rate, heave rate) mode. Gains tuned on validation scenes only:
#   make sweep EXP=transmission_escape ARGS="trainer.split=val trainer.final_eval_episodes=12 algo.kp_yaw=1,2,4"
# and the winner written here; then `make train EXP=transmission_escape` scores the 50 test episodes.
defaults:
  - /shared/obstacle_closed_loop
  - override /perception: transmission_cnn
  - override /algo: transmission_escape

task:
  action_mode: continuous
perception:
  checkpoint: latest
  observe:
    in_key: rgb
    out_key: transmission
    # float32, channels-last, one image a pass. The trained CNN per 416x128 frame, one thread, on the
    # 2-core AMD EPYC without AVX-512 (2026-12-18): 22.8 ms so, 44.6 ms at 8 images a pass, 229 ms in
    # bfloat16 at 8 a pass (no bf16 units: emulated). bf16 + channels-last gave 119 against 21 frames/s
    # fp32 on the CPU of an earlier development machine.
    bf16: false
    channels_last: true
    batch: 1
algo:
  # chosen on 12 validation episodes (make sweep ... algo.kp_yaw=1,2,4): distance made good 9.42 /
  # 8.31 / 9.93 m, collision rate 0.67 / 0.83 / 0.75; the other gains at their defaults
  kp_yaw: 4.0
trainer:
  final_eval_episodes: 50
