defaults:
  - /schema/task/underwater_waypoint@_here_
  - _self_
