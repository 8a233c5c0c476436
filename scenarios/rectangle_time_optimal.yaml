# The rectangle of rectangle_2s (1.0 m x 0.5 m about (0, 0, 1)) at the fastest lap whose leg forces stay
# within 1 kN: the time_optimal trajectory times the rectangle's geometry by reachability analysis along the
# SRSPM's exact inverse dynamics. The platform stops at each corner (a velocity jump there would need an
# infinite force) and accelerates and brakes at the limit in between: a lap of about 1.24 s, where the
# constant-speed 2 s lap asks 6.6 kN at its corners. Tracked by computed torque at 1 kHz, from rest on the path;
# rectangle_time_optimal_mpc is the same timing under the MPC with the 1 kN limit hard.
name: rectangle_time_optimal
kind: tracking
description: SRSPM rectangle of rectangle_2s at the fastest lap within 1 kN per leg, computed torque
model: srspm
trajectory:
  type: time_optimal
  path: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
  limits: {tau: 1000.0}
  grid: 400
initial: {offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
