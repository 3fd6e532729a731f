defaults:
  - /schema/algo/policy_search@_here_
  - _self_
