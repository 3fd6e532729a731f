defaults:
  - /schema/trainer/perception@_here_
  - _self_
