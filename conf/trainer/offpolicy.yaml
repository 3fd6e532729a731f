defaults:
  - /schema/trainer/offpolicy@_here_
  - _self_
