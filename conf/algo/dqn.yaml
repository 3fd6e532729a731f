defaults:
  - /schema/algo/dqn@_here_
  - _self_
