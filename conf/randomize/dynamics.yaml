# Domain randomisation of the vehicle and the current only, for any vehicle file (no parameter sets
# needed: the damping is scaled, not blended). For the state-only waypoint task (girona500), whose
# damping file values are chosen, not identified.
defaults:
  - /schema/randomize/domain@_here_
  - _self_

vehicle:
  mass_scale: [0.95, 1.15]         # estimate: as conf/randomize/underwater.yaml
  damping_sets: []
  # Estimate: x0.7-1.3. The two BlueROV2 identifications differ by 3.4x (X_u) to 7.8x (X_|u|u), so a
  # chosen damping is uncertain by at least this much.
  damping_scale: [0.7, 1.3]
  # Estimate: thrust 0.8-1 x the file's (battery sag and fouling); the girona500's thrust is itself an
  # assumption (its vehicle file).
  thrust_scale: [0.8, 1.0]
current:
  speed: [0.0, 0.3]                # m/s, estimate: as conf/randomize/underwater.yaml
  direction_deg: [0.0, 360.0]
