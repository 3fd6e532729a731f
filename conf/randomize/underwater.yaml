# Domain randomisation of the underwater tasks: water, sun depth, vehicle light, camera effects,
# vehicle and current, drawn per episode (uwrl/sim/randomize.py; docs/underwater.md "Domain
# randomisation"). A state-only task (sim=fossen) applies vehicle and current and records the rest
# as not applicable. Every range is [low, high], uniform.
defaults:
  - /schema/randomize/domain@_here_
  - _self_

water:
  # Solonenko & Mobley 2015 presets (conf/water/) from clear oceanic to moderately turbid coastal
  # water, green attenuation length 1/c = 9.7 (IB) ... 0.8 m (3C). 5C, 7C and the harbour (1/c <= 0.64 m)
  # are left out: at the obstacle field's 1-10 m ranges they leave the camera almost nothing to see.
  types: [jerlov_IB, jerlov_II, jerlov_III, coastal_1C, coastal_3C]
  # Estimate: spread within a type. Neighbouring types differ ~2.7x in green c (1C 0.463, 3C 1.23 1/m),
  # so x0.8-1.25 widens each type without reaching its neighbour.
  attenuation_scale: [0.8, 1.25]
  # Estimate: B_inf's 0.31 = 1 / (4 mu_d) with the mean cosine mu_d = 0.8 (uwrl/sim/optics.py
  # BACKSCATTER_SCALE); mu_d between 0.6 and 0.9 gives x0.89-1.33.
  backscatter_scale: [0.89, 1.33]
  # Estimate: the site 0-20 m deeper than the scene's z (optics.depth_offset): the upper water where
  # the sun still lights the scene (coastal_1C green: exp(-0.121 x 20) = 9 % of the surface's light).
  depth_offset: [0.0, 20.0]
light:
  # Estimate: half the episodes with the vehicle's lamp on, as ROV pilots switch it by the ambient light.
  probability: 0.5
  # Estimate, in units of the sun's irradiance just below the surface at 1 m on the axis: 0.5-2 x
  # (docs/water_panel_light.png uses 2.0 at 25 m extra depth).
  intensity: [0.5, 2.0]
camera:
  # Estimate: sensor noise of a compressed 8-bit ROV camera stream, 0-5 DN of 255 (0-0.02).
  noise_std: [0.0, 0.02]
  # Estimate: forward scatter up to 0.3 1/m (optics.forward_scatter: blur weight 1 - exp(-0.3 r), 0.78
  # at 5 m), a fraction of the types' b (0.06-1.36 1/m green): most of b is small-angle scatter.
  forward_scatter: [0.0, 0.3]
  blur_sigma_px: [1.0, 2.5]        # px, estimate: the blurred part's Gaussian at 416 px across
  marine_snow: [0, 20]             # specks per frame, estimate
vehicle:
  # Estimate: the BlueROV2 Heavy's 13.5 kg ([vB22], the vehicle file) from 5 % lighter (no spare
  # ballast) to 15 % heavier (payload ~2 kg: gripper, sonar, extra battery), trimmed as the file's vehicle.
  mass_scale: [0.95, 1.15]
  # The two published identifications of the BlueROV2's damping (the vehicle file's parameter_sets):
  # von Benzon et al. 2022 Table A1 (top speed 0.90 m/s in this model) and Wu 2018 (2.5 m/s); Blue
  # Robotics' ~1.5 m/s lies between. The blend weight of Wu's set is uniform in [0, 1].
  damping_sets: [vonbenzon2022, wu2018]
  damping_blend: [0.0, 1.0]
  damping_scale: [1.0, 1.0]
  # T200 bollard thrust from 12 V to 16 V: the 12 V maxima are 3.71 / 5.25 = 0.71 (forward) and
  # 2.92 / 4.07 = 0.72 (reverse) of the 16 V table's (Blue Robotics T200 performance data, the
  # vehicle file's [T200]); the curve's shape taken as voltage-independent, as the file's 12 V table.
  thrust_scale: [0.71, 1.0]
current:
  # Estimate: coastal/harbour currents a BlueROV2 is flown in, up to 0.3 m/s, a third of its 0.9 m/s
  # top speed in this model (vB22), so the tasks stay solvable; any horizontal direction.
  speed: [0.0, 0.3]
  direction_deg: [0.0, 360.0]
