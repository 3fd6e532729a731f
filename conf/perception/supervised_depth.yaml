defaults:
  - /schema/perception/supervised_depth@_here_
  - _self_
