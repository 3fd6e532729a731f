defaults:
  - /schema/sim/fossen@_here_
  - _self_
