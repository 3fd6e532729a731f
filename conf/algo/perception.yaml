defaults:
  - /schema/algo/perception@_here_
  - _self_
