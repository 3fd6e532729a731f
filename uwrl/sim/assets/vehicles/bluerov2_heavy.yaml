# BlueROV2 Heavy (Blue Robotics), Fossen 6-DOF parameters.
#
# Conventions (see uwrl/sim/vehicles.py): body frame FRD (x forward, y starboard, z down),
# origin CO at the centre of gravity. Hydrodynamic coefficients are stored as POSITIVE
# magnitudes; Fossen's derivatives are their negatives (X_udot = -added_mass[0],
# X_u = -damping_linear[0], X_|u|u = -damping_quadratic[0], ...).
# Order of 6-vectors: surge, sway, heave, roll, pitch, yaw.
#
# [vB22] M. von Benzon, F. F. Sorensen, E. Uth, J. Jouffroy, J. Liniger, S. Pedersen,
#        "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot",
#        J. Mar. Sci. Eng. 10(12):1898, 2022, Table A1 (Heavy configuration), as used in
#        the authors' public MATLAB/Simulink code (values below match that code).
# [T200] Blue Robotics T200 thruster technical details, performance chart at 16 V.
# [ArduSub] ArduSub "Vectored 6DOF" frame (BlueROV2 Heavy motor layout).

name: bluerov2_heavy

mass: 13.5            # kg, [vB22] Table A1 (Heavy, in air)
volume: 0.0134        # m^3 displaced, [vB22] Table A1. With rho=1000, g=9.81: B=131.45 N < W=132.44 N,
                      # i.e. about 1 N net weight (as in the public code); use rho=1025 or
                      # VehicleParams.neutrally_buoyant() for other trims.
rho: 1000.0           # kg/m^3, fresh water as in [vB22]'s code (1025 for sea water)
g: 9.81               # m/s^2, project standard ([vB22]'s code uses 9.82)

r_g: [0.0, 0.0, 0.0]      # m, CG = body origin, [vB22]
r_b: [0.0, 0.0, -0.01]    # m, CB 0.01 m ABOVE the CG (negative z in FRD), [vB22]

inertia: [0.26, 0.23, 0.37]   # kg m^2, Ixx Iyy Izz about CG, [vB22] Table A1 (products neglected there)

# Added mass magnitudes -X_udot, -Y_vdot, -Z_wdot, -K_pdot, -M_qdot, -N_rdot, [vB22] Table A1.
# Units kg (linear) and kg m^2 (angular). Note Z_wdot magnitude 18.69 > m = 13.5.
added_mass: [6.36, 7.12, 18.69, 0.186, 0.135, 0.222]

# Linear damping magnitudes -X_u, -Y_v, -Z_w, -K_p, -M_q, -N_r, [vB22] Table A1.
# Units N s/m and N m s/rad.
damping_linear: [13.7, 0.0, 33.0, 0.0, 0.8, 0.0]

# Quadratic damping magnitudes -X_|u|u, ..., -N_|r|r, [vB22] Table A1.
# Units N s^2/m^2 and N m s^2/rad^2.
damping_quadratic: [141.0, 217.0, 190.0, 1.19, 0.47, 1.50]

thrusters:
  curve: linear           # command in [-1, 1] -> thrust, asymmetric linear map. ASSUMPTION: the
                          # T200 thrust vs. PWM chart is close to linear outside the dead band
                          # (about half of the maximum at half command), so a linear map is used.
  forward_max: 51.5       # N, [T200] 5.25 kgf maximum forward thrust at 16 V
  reverse_max: 40.2       # N, [T200] 4.1 kgf maximum reverse thrust at 16 V
  time_constant: 0.1      # s, ASSUMPTION (first-order motor/propeller lag; not from a datasheet)
  # Positions (m, FRD from CG) and positive-thrust directions. Horizontal: [vB22] public
  # allocation code (+-0.156, +-0.111, 0.085) at +-45 deg; vertical: same code's moment
  # arms (x +-0.120, y +-0.218); their z does not enter (thrust along z). Signs of the
  # directions follow the propeller handedness of the [ArduSub] layout used there.
  units:
    - {name: t1_front_right,  position: [0.156, 0.111, 0.085],   direction: [0.70710678, -0.70710678, 0.0]}
    - {name: t2_front_left,   position: [0.156, -0.111, 0.085],  direction: [0.70710678, 0.70710678, 0.0]}
    - {name: t3_rear_right,   position: [-0.156, 0.111, 0.085],  direction: [-0.70710678, -0.70710678, 0.0]}
    - {name: t4_rear_left,    position: [-0.156, -0.111, 0.085], direction: [-0.70710678, 0.70710678, 0.0]}
    - {name: t5_vert_front_right, position: [0.120, 0.218, 0.0],   direction: [0.0, 0.0, -1.0]}
    - {name: t6_vert_front_left,  position: [0.120, -0.218, 0.0],  direction: [0.0, 0.0, 1.0]}
    - {name: t7_vert_rear_right,  position: [-0.120, 0.218, 0.0],  direction: [0.0, 0.0, 1.0]}
    - {name: t8_vert_rear_left,   position: [-0.120, -0.218, 0.0], direction: [0.0, 0.0, -1.0]}

# Informational (not used by the dynamics): overall size in m, as listed with the same
# parameter set in public BlueROV2 Heavy simulator configs (approximate).
dimensions: {length: 0.46, width: 0.58, height: 0.38}
