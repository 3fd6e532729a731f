# Domain randomisation of the water column alone (type, attenuation, backscatter, sun depth); the
# sources of the ranges are in conf/randomize/underwater.yaml.
defaults:
  - /schema/randomize/domain@_here_
  - _self_

water:
  types: [jerlov_IB, jerlov_II, jerlov_III, coastal_1C, coastal_3C]
  attenuation_scale: [0.8, 1.25]
  backscatter_scale: [0.89, 1.33]
  depth_offset: [0.0, 20.0]
