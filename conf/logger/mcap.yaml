defaults:
  - /schema/logger/mcap@_here_
  - _self_
