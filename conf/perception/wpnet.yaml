defaults:
  - /schema/perception/wpnet@_here_
  - _self_
