# The 6-PUS of models/pus6.yaml with ball-screw sliders; the actuators section is this project's
# assumption (models/README.md).
# 6-PUS hexapod: actuated sliders on vertical rails at the base vertices, universal joints on the
# sliders, rods of fixed length, spherical joints at the platform. A machine-tool-sized example
# (no report table): uniform rods, a disc-like platform. Keys, units and sources: models/README.md.
name: pus6_electric
mechanism: pus
description: the 6-PUS with ball-screw-driven sliders
source: "the 6-PUS of models/pus6.yaml; the actuators are assumptions of this project (models/README.md)"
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
actuators:             # ball-screw sliders: assumptions (models/README.md)
  transmission: {type: screw, lead: 0.020, ratio: 1.0}
  rotor_inertia: 1.0e-4  # [kg m^2]: 9.9 kg reflected onto each slider
  friction:              # linear guide and screw, load side
    coulomb: 15.0        # [N]
    static: 20.0         # [N]
    stribeck_velocity: 0.005   # [m/s]
    viscous: 100.0       # [N s/m]
    smoothing_velocity: 1.0e-3 # [m/s]
  motor:
    torque_constant: 0.4 # [N m/A]
    current_limit: 10.0  # [A] peak: 1257 N on the slider
    speed_limit: 314.0   # [rad/s] 3000 rpm: 1 m/s of slider
    current_bandwidth: 1000.0  # [Hz]
