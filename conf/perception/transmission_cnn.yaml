defaults:
  - /schema/perception/transmission_cnn@_here_
  - _self_
