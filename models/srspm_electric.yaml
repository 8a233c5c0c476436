# The SRSPM of models/srspm.yaml (report Table A.1, as read in docs/conventions.md) with electric
# cylinders; the actuators section is this project's assumption. Keys, units and sources: models/README.md.
name: srspm_electric
mechanism: ups
description: the SRSPM with electric cylinders (servo motor, ball screw, friction, current loop)
source: "report Table A.1 for the mechanism; the actuators are assumptions of this project (models/README.md)"
gravity: 9.81
base:
  radius: 1.0          # r_b [m]
  pair_angle: 0.2985   # gamma_b [rad]
platform:
  radius: 0.5803       # r_t [m]
  pair_angle: 0.6573   # gamma_t [rad]
  mass: 0.20339        # [kg]
  inertia: [1.17172, 1.17172, 2.34310]   # about the centre, platform axes [kg m^2]
cylinder:              # first link, hinged at b_i
  mass: 11.3404        # [kg]
  length: 1.5          # [m]
  com: 0.75            # from b_i along the leg [m]
  inertia: [2.1272, 2.1272, 0.00173]     # about the COM, leg axes [kg m^2]
piston:                # second link, hinged at a_i
  mass: 1.15719        # [kg]
  length: 0.5          # [m]
  com: 0.25            # from a_i back along the leg [m]
  inertia: [0.02431, 0.02431, 0.00040]   # about the COM, leg axes [kg m^2]
home: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]   # level reference pose [m, Gibbs] (codegen example, pivot choice)
workspace:             # box of mostly reachable poses: pivot choice and tests
  centre: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
  half_width: [0.5, 0.5, 0.5, 0.35, 0.35, 0.35]
limits:                # joint limits; wide enough for every shipped scenario (models/README.md)
  actuator: [0.5, 5.0]   # leg length [m]: the reference free fall reaches 0.599 m and 4.773 m
  base_cone: null        # none: the reference free fall takes the platform through the base plane (173 deg)
  platform_cone: null
actuators:             # electric cylinders: assumptions, not the report's (models/README.md says why)
  transmission: {type: screw, lead: 0.010, ratio: 1.0}   # 10 mm ball screw driven directly
  rotor_inertia: 1.5e-4  # [kg m^2] a 750 W servo's rotor: 59.2 kg reflected onto each leg
  friction:              # seals and screw, load side
    coulomb: 20.0        # [N]
    static: 30.0         # [N] Stribeck peak at rest
    stribeck_velocity: 0.005   # [m/s]
    viscous: 200.0       # [N s/m]
    smoothing_velocity: 1.0e-3 # [m/s]
  motor:
    torque_constant: 0.9 # [N m/A]
    current_limit: 20.0  # [A] peak (about 3 times rated): 11.3 kN on the leg
    speed_limit: 628.0   # [rad/s] 6000 rpm: 1 m/s of leg
    current_bandwidth: 1000.0  # [Hz]
