# Dietmaier's general 6-6 Gough-Stewart platform: the geometry whose 40 forward-kinematics solutions are
# all real (P. Dietmaier, "The Stewart-Gough platform of general geometry can have 40 real postures",
# Advances in Robot Kinematics, 1998). The attachment points are the paper's; its leg lengths, which give
# the 40 postures, are in docs/geometry.md. The masses and inertias are example numbers (no machine was
# built to these points). Keys, units and sources: models/README.md.
name: dietmaier
mechanism: ups
description: Dietmaier's general 6-6 Gough-Stewart platform (40 real postures), example inertia
source: "attachment points: Dietmaier (1998), as used by forward-kinematics test suites; masses and inertias: example"
gravity: 9.81
base:
  points:              # b_i, base frame [m]
    - [0.0, 0.0, 0.0]
    - [1.107915, 0.0, 0.0]
    - [0.549094, 0.756063, 0.0]
    - [0.735077, -0.223935, 0.525991]
    - [0.514188, -0.526063, -0.368418]
    - [0.590473, 0.094733, -0.205018]
platform:
  points:              # a_i, platform frame [m]; leg i joins b_i to a_i
    - [0.0, 0.0, 0.0]
    - [0.542805, 0.0, 0.0]
    - [0.956919, -0.528915, 0.0]
    - [0.665885, -0.353482, 1.402538]
    - [0.478359, 1.158742, 0.107672]
    - [-0.137087, -0.235121, 0.353913]
  mass: 2.0            # [kg] (example)
  inertia: [0.2, 0.2, 0.3]   # about the platform frame's origin, platform axes [kg m^2] (example)
cylinder:
  mass: 1.0            # [kg] (example)
  length: 0.6          # [m] (drawing only)
  com: 0.3             # from b_i along the leg [m]
  inertia: [0.03, 0.03, 0.0005]   # about the COM, leg axes [kg m^2]
piston:
  mass: 0.5            # [kg] (example)
  length: 0.6          # [m] (drawing only)
  com: 0.3             # from a_i back along the leg [m]
  inertia: [0.015, 0.015, 0.0002]  # about the COM, leg axes [kg m^2]
home: [0.5, 0.0, 1.0, 0.0, 0.0, 0.0]   # a level pose above the base [m, Gibbs] (codegen example, pivot choice)
workspace:
  centre: [0.5, 0.0, 1.0, 0.0, 0.0, 0.0]
  half_width: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
limits:                # none: every one of the 40 postures is admitted
  actuator: null
  base_cone: null
  platform_cone: null
