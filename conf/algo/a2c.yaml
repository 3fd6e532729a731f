defaults:
  - /schema/algo/a2c@_here_
  - _self_
