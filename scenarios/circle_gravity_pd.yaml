# The circle of circle.yaml with the classical baseline: PD in actuator space plus gravity
# compensation, its gains matched to computed torque's omega_n = sqrt(2000) rad/s through the
# actuator-space mass at home. It cancels gravity but not inertia: compare max_error_after_settle_m
# with circle.yaml's.
name: circle_gravity_pd
kind: tracking
description: SRSPM circle (0.4 m, 1.57 s) with PD + gravity compensation in actuator space at 1 kHz
model: srspm
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: gravity_pd, rate: 1000.0}
