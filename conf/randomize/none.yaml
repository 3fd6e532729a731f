# No domain randomisation (the default): every episode runs the sim as configured.
defaults:
  - /schema/randomize/domain@_here_
  - _self_
