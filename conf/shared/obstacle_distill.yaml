# @package _global_
# Teacher-student distillation on the closed-loop obstacle task (issue 14): the privileged wavefront
# expert (algo=obstacle_planner, conf/exp/obstacle_expert.yaml) labels every state the student's own
# rollouts visit with its set of optimal actions (those within its tie tolerance of the best); the
# student (algo=dagger) sees only the task's camera observation and acts greedily.
# Expert vs student: the expert reads the training core's true pose and the scene's footprints
# itself (DAgger's attach_expert), so the task stays task.privileged=false and the observation is
# the image alone (task.observation, set by conf/exp/obstacle_distill_{depth,rgb}.yaml).
# Evaluation: the student only, on the same 50 test scenes as every row of make obstacle-table.
# Included by the experiments (not one itself).
defaults:
  - /shared/obstacle_closed_loop
  - override /algo: dagger
  - override /trainer: distill

threads: 1
task:
  privileged: false        # the student's observation: no pose, no footprints
algo:
  expert: obstacle_planner # its settings: the schema's defaults, as obstacle_expert's
  hidden: 256
  frames: 0                # every channel of the one image: the task stacks no frames (RGB has 3 channels)
  lr: 1.0e-3
  batch_size: 64
  learning_starts: 2000
  beta_start: 1.0          # the expert drives at first (its states: the ones the student must learn first) ...
  beta_end: 0.0            # ... then the student alone, labelled where it goes (DAgger)
trainer:
  num_envs: 8
  frames_per_batch: 64
  eval_episodes: 10        # validation scenes
  final_eval_episodes: 50  # test scenes (DESIGN.md §7), the obstacle table's
