# 6-PUS hexapod: actuated sliders on vertical rails at the base vertices, universal joints on the
# sliders, rods of fixed length, spherical joints at the platform. A machine-tool-sized example
# (no report table): uniform rods, a disc-like platform. Keys, units and sources: models/README.md.
name: pus6
mechanism: pus
description: 6-PUS hexapod, vertical rails, 0.75 m rods, example parameters
source: "example parameters (uniform rods m L^2 / 12, thin-disc platform); see models/README.md"
gravity: 9.81
base:
  radius: 0.7          # rails at the base vertices [m]
  pair_angle: 0.35     # [rad]
platform:
  radius: 0.4          # [m]
  pair_angle: 0.5      # [rad]
  mass: 8.0            # [kg]
  inertia: [0.32, 0.32, 0.64]          # about the centre, platform axes [kg m^2]
slider:
  mass: 1.5            # translates along its rail only [kg]
  length: 1.0          # rail drawn from the base vertex up [m]
rod:
  mass: 0.6            # [kg]
  length: 0.75         # between the joints [m]
  com: 0.375           # mid-length [m]
  inertia: [0.028125, 0.028125, 6.75e-5]   # uniform rod, 15 mm radius, rod axes [kg m^2]
ik_branch: 1           # +1: the slider below its platform vertex
home: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]   # level reference pose [m, Gibbs]: sliders at 0.394 m
workspace:
  centre: [0.0, 0.0, 1.05, 0.0, 0.0, 0.0]
  half_width: [0.12, 0.12, 0.2, 0.15, 0.15, 0.15]
limits:                  # joint limits (models/README.md)
  actuator: [0.0, 1.0]     # slider travel along the 1 m rail [m]: the shipped scenarios span 0.064 to 0.675 m
  base_cone: 1.3           # rod within 74.5 deg of its rail at the universal joint (shipped: 55.8 deg) [rad]
  platform_cone: 1.3       # rod within 74.5 deg of the platform normal (shipped: 72.2 deg) [rad]
