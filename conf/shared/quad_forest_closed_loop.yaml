# @package _global_
# The closed-loop quadrotor task every seed-003 waypoint row is measured on (issue 16 §6): the seed's
# waypoint task in the forest world of conf/shared/quad_forest.yaml. Included by the experiments (not
# one itself): a waypoint (<= 3 m) + quaternion every 0.25 s, flown as a position carrot at <= 1.5 m/s.
defaults:
  - /shared/quad_forest
  - override /task: quad_waypoint

task:
  policy_hz: 4.0
  max_waypoint: 3.0
  speed_max: 1.5
