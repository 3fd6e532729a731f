defaults:
  - /schema/perception/none@_here_
  - _self_
