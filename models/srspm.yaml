# Semi-Regular Stewart Platform (6-UPS), report Table A.1 as read in docs/conventions.md.
# Keys, units and sources: models/README.md.
name: srspm
mechanism: ups
description: Semi-Regular Stewart Platform, 6-UPS, report Table A.1
source: "report Table A.1; masses of the two leg links read as swapped (docs/conventions.md says why)"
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
