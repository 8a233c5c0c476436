# The 2 s rectangle of rectangle_2s.yaml with PD + gravity compensation (gains matched to computed
# torque's omega_n): at 1.5 m/s, far above the ~0.1 m/s the report's review gives this baseline.
name: rectangle_2s_gravity_pd
kind: tracking
description: SRSPM rectangle (1.0 x 0.5 m, 2 s) with PD + gravity compensation in actuator space
model: srspm
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: gravity_pd, rate: 1000.0}
