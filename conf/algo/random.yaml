defaults:
  - /schema/algo/random@_here_
  - _self_
