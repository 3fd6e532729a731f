# Girona 500-like hovering AUV (University of Girona / CIRS), Fossen 6-DOF parameters.
#
# MOST NUMBERS HERE ARE ESTIMATES: only the mass, the overall size, the three-hull layout
# and the 5-thruster configuration come from the vehicle's public description. Each
# estimate says how it was made. Treat the vehicle as "Girona 500-like".
#
# Conventions (see uwrl/sim/vehicles.py): body frame FRD, origin CO at the centre of
# buoyancy; coefficients stored as POSITIVE magnitudes (Fossen derivative = -value).
# Order of 6-vectors: surge, sway, heave, roll, pitch, yaw.
#
# [Ribas12] D. Ribas, N. Palomeras, P. Ridao, M. Carreras, A. Mallios, "Girona 500 AUV:
#           From Survey to Intervention", IEEE/ASME Trans. Mechatronics 17(1):46-53, 2012:
#           1.5 m long, 1.0 m wide, 1.0 m high, about 140 kg in air (basic configuration),
#           three hulls (two upper hulls with flotation foam, one lower hull with the
#           pressure housing) -> CG well below CB; basic thruster set: 2 surge, 2 heave,
#           1 sway.
# [UWSim]   public UWSim "underwater_vehicle_dynamics" g500 configuration (thruster moment
#           arms dh = 0.4 m, dv = 0.35 m; actuator time constant 0.2 s; CG 0.05 m below CO).
#
# Hull model used for the estimates ("3-hull model"): three prolate spheroids/cylinders
# of length 1.5 m sharing the displaced mass (46.7 kg each, equivalent spheroid diameter
# 0.244 m, L/D = 6.15), upper hulls at (0, +-0.30, -0.25) m and the lower hull at
# (0, 0, +0.25) m from the CG; in-air mass split 70 kg lower / 35 kg each upper.

name: girona500

mass: 140.0           # kg, [Ribas12] (basic configuration, in air)
volume: 0.140         # m^3, ESTIMATE: chosen so that B == W at rho = 1000 (neutrally buoyant
                      # by default, as the vehicle is trimmed); at rho = 1025 it is ~2.5 % buoyant.
rho: 1000.0           # kg/m^3 (fresh water; 1025 for sea water)
g: 9.81               # m/s^2

r_b: [0.0, 0.0, 0.0]      # m, CO placed at the centre of buoyancy (definition)
r_g: [0.0, 0.0, 0.08]     # m, ESTIMATE: CG 8 cm below CB, from the 3-hull model below (70 kg lower
                          # hull, 35 kg per upper hull, equal hull volumes -> the CB, at the centroid
                          # of the hull centres, lies 0.083 m above the CG). [Ribas12]
                          # states the large CG-CB separation makes it passively stable in roll/pitch;
                          # [UWSim] uses 0.05 m. Note the Munk moment (Z_a - X_a) u w lowers the pitch
                          # stiffness W*BG by (Z_a - X_a) u^2: it stays positive below u ~ 0.95 m/s.

inertia: [16.6, 35.8, 33.3]   # kg m^2 about CG, ESTIMATE from the 3-hull model (solid cylinders
                              # D = 0.3 m, parallel-axis terms included; frame mass lumped into hulls)

# Added mass magnitudes, ESTIMATE: 3-hull model with Lamb's prolate-spheroid factors for
# L/D = 6.15 (k1 = 0.044, k2 = 0.920, k' = 0.770; Fossen 2011 sec. 6.4 / Imlay 1961),
# summed over hulls with hull offsets (roll: sway/heave of offset hulls; pitch/yaw: k' terms
# plus surge of offset hulls). Hull interaction, frame and thrusters neglected; diagonal.
# kg (linear), kg m^2 (angular).
added_mass: [6.1, 128.8, 128.8, 15.8, 12.8, 12.8]

# Damping, ESTIMATE. Quadratic: 0.5 rho Cd A with A_x = 0.35 m^2 (Cd 0.6), A_y = 0.9 m^2
# (Cd 1.0), A_z = 1.0 m^2 (Cd 1.0); rotational by strip theory 0.5 rho Cd h (L/2)^4 / 2
# (yaw h = 0.6, pitch h = 0.7 over L = 1.5; roll over the 1.0 m width, L = 1.5).
# Linear: translational terms ~10-15 % of the quadratic value at 1 m/s; rotational terms
# chosen for damping ratios ~0.2-0.3 of the roll/pitch restoring oscillation (not measured). Resulting top speeds with the thrust below:
# surge ~1.0 m/s (2 x 60 N), sway ~0.31 m/s (60 N), heave ~0.44 m/s (2 x 60 N).
# Units N s/m, N m s/rad (linear); N s^2/m^2, N m s^2/rad^2 (quadratic).
damping_linear: [15.0, 50.0, 50.0, 20.0, 30.0, 10.0]
damping_quadratic: [105.0, 450.0, 500.0, 23.4, 55.0, 47.5]

thrusters:
  curve: linear           # ASSUMPTION (same map as the BlueROV2 file)
  forward_max: 60.0       # N, ASSUMPTION: order of magnitude giving ~1 m/s surge (~2 knots) with
                          # two thrusters; not from a thruster datasheet
  reverse_max: 45.0       # N, ASSUMPTION: 75 % of forward, typical of asymmetric propellers
  time_constant: 0.2      # s, [UWSim] actuator time constant (assumption, not measured)
  # Positions (m, FRD from CO) and positive-thrust directions. Moment arms from [UWSim]
  # (surge thrusters y = +-0.4 -> yaw; heave thrusters x = +-0.35 -> pitch); the x of the
  # surge thrusters (aft, -0.6) and the sway thruster at CO are ESTIMATES from the layout.
  units:
    - {name: surge_starboard, position: [-0.6, 0.4, 0.0],  direction: [1.0, 0.0, 0.0]}
    - {name: surge_port,      position: [-0.6, -0.4, 0.0], direction: [1.0, 0.0, 0.0]}
    - {name: heave_aft,       position: [-0.35, 0.0, 0.0], direction: [0.0, 0.0, 1.0]}
    - {name: heave_fore,      position: [0.35, 0.0, 0.0],  direction: [0.0, 0.0, 1.0]}
    - {name: sway,            position: [0.0, 0.0, 0.0],   direction: [0.0, 1.0, 0.0]}

# Informational (not used by the dynamics), [Ribas12]
dimensions: {length: 1.5, width: 1.0, height: 1.0}   # m
