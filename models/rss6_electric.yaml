# The 6-RSS of models/rss6.yaml with geared servo motors; the actuators section is this project's
# assumption (models/README.md).
# 6-RSS manipulator, report Table 6.3 (conventions: docs/conventions.md). Keys, units and sources: models/README.md.
name: rss6_electric
mechanism: rss
description: the 6-RSS with geared servo motors on the cranks
source: "report Table 6.3 for the mechanism; the actuators are assumptions of this project (models/README.md)"
gravity: 9.81
base:
  radius: 1.0          # r_b [m]
  pair_angle: 0.8080   # gamma_b [rad]
platform:
  radius: 0.6          # r_t [m]
  pair_angle: 0.4040   # gamma_t [rad]
  mass: 200.2033       # [kg]
  inertia: [1.1717, 1.1717, 2.3431]   # about the centre, platform axes [kg m^2]
crank:                 # actuated revolute at b_i, axis tangent to the base circle
  mass: 0.4320         # [kg]
  length: 0.70         # [m]
  com: 0.35            # mid-length [m]
  inertia: [0.1764, 0.1764, 5.4e-6]   # about the COM, crank axes [kg m^2]
rod:                   # S-S link from the crank tip to the platform vertex
  mass: 0.5060         # [kg]
  length: 0.82         # [m]
  com: 0.41            # mid-length [m]
  inertia: [0.0283, 0.0283, 0.0]      # axial moment left out: the rod's spin is idle
ik_branch: 1           # +1: the crank tilted outwards
home: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]   # level reference pose [m, Gibbs] (codegen example, pivot choice)
workspace:             # box of mostly reachable poses: pivot choice and tests
  centre: [0.0, 0.0, 0.4, 0.0, 0.0, 0.0]
  half_width: [0.25, 0.25, 0.25, 0.25, 0.25, 0.25]
limits:                # joint limits; wide enough for every shipped scenario (models/README.md)
  actuator: [-1.0, 1.2]  # crank angle [rad]: the shipped scenarios span -0.445 to 0.499 rad
  tip_cone: 2.6          # rod within 149 deg of its crank's axis at the crank-tip joint (shipped: 140.6 deg) [rad]
  platform_cone: 2.9     # rod within 166 deg of the platform normal (shipped: 158.5 deg) [rad]
actuators:             # geared servo motors on the cranks: assumptions (models/README.md)
  transmission: {type: gear, ratio: 50.0}
  rotor_inertia: 5.0e-5  # [kg m^2]: 0.125 kg m^2 reflected onto each crank
  friction:              # gearbox and bearings, load side
    coulomb: 5.0         # [N m]
    static: 8.0          # [N m]
    stribeck_velocity: 0.05    # [rad/s]
    viscous: 10.0        # [N m s/rad]
    smoothing_velocity: 1.0e-3 # [rad/s]
  motor:
    torque_constant: 0.9 # [N m/A]
    current_limit: 20.0  # [A] peak: 900 N m on the crank
    speed_limit: 314.0   # [rad/s] 3000 rpm: 6.3 rad/s of crank
    current_bandwidth: 1000.0  # [Hz]
