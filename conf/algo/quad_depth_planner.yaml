# Waypoint planner on the depth image (issue 16 §6): the image's points in the flight band, a fan of
# 17 headings over +-40 deg, the one nearest the goal free for 3 m, a waypoint 1.5 m along it. Every
# field: uwrl/algos/depth_planner.py DepthPlannerConfig.
defaults:
  - /schema/algo/quad_depth_planner@_here_
  - _self_
