defaults:
  - /schema/trainer/evaluate@_here_
  - _self_
