# @package _global_
# The seed-003 table's row on ground-truth depth (issue 16 §6): the fan planner (no learning, no map)
# on the simulator's depth image, its waypoint every 0.25 s to the controller, on the same 50 forest
# test scenes as the expert and straight-ahead rows. Its settings are the schema's defaults
# (uwrl.algos.depth_planner.DepthPlannerConfig); tune on validation scenes only (trainer.split=val).
defaults:
  - /shared/quad_forest_closed_loop
  - override /algo: quad_depth_planner
