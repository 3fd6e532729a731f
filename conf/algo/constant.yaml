defaults:
  - /schema/algo/constant@_here_
  - _self_
