# The SRSPM as it really is, for trying a kinematic calibration: every attachment point of
# models/srspm.yaml up to 1 mm off its drawing, each leg's length at the encoder's zero up to 0.5 mm off
# and each encoder's scale up to 1e-3 off (srspm_ctrl.calibration.machines.perturbed_spec, seed 2026).
# Made-up numbers, not a measured machine: the truth a simulated tracker measures (docs/calibration.md).
# Keys, units and sources: models/README.md.
name: srspm_off_drawing
mechanism: ups
description: the SRSPM off its drawing by up to 1 mm (an example machine to calibrate)
source: "models/srspm.yaml with random errors (perturbed_spec, seed 2026)"
gravity: 9.81
base:
  points:              # b_i, base frame [m]
    - [0.9882407, -0.1484167, -0.0000655]
    - [0.9886239, 0.1484063, 0.0005810]
    - [-0.3648562, 0.9301007, 0.0003056]
    - [-0.6236198, 0.7829834, 0.0008397]
    - [-0.6229447, -0.7815440, 0.0000303]
    - [-0.3650147, -0.9308492, -0.0003224]
platform:
  points:              # a_i, platform frame [m]
    - [0.4363840, -0.3825542, 0.0000516]
    - [0.4366900, 0.3823332, -0.0009743]
    - [0.1123090, 0.5690381, -0.0006092]
    - [-0.5490520, 0.1871715, -0.0004000]
    - [-0.5498229, -0.1865516, 0.0005949]
    - [0.1126270, -0.5696175, 0.0008936]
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
encoders:            # leg length = offset + scale * reading
  offset: [0.0000634, -0.0000672, 0.0004004, -0.0001807, 0.0001960, -0.0001862]   # [m]
  scale: [0.9995231, 1.0004017, 0.9994558, 0.9999862, 1.0001601, 0.9993778]   # [-]
