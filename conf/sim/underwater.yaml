defaults:
  - /schema/sim/underwater@_here_
  - _self_
