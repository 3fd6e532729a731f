defaults:
  - /schema/perception/monodepth@_here_
  - _self_
