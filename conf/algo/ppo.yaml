defaults:
  - /schema/algo/ppo@_here_
  - _self_
