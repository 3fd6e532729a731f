defaults:
  - /schema/trainer/onpolicy@_here_
  - _self_
