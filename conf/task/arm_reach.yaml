defaults:
  - /schema/task/arm_reach@_here_
  - _self_
