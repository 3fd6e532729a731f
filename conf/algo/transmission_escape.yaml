defaults:
  - /schema/algo/transmission_escape@_here_
  - _self_
