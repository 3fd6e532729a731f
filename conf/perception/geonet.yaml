defaults:
  - /schema/perception/geonet@_here_
  - _self_
