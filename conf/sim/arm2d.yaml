defaults:
  - /schema/sim/arm2d@_here_
  - _self_
