# rectangle_time_optimal under model-predictive control with the leg forces limited to 1 kN (hard): the
# timing already asks up to 1 kN of each leg, so the MPC keeps to the path with what is left.
name: rectangle_time_optimal_mpc
kind: tracking
description: SRSPM rectangle at the fastest lap within 1 kN per leg, MPC with the 1 kN limit hard
model: srspm
trajectory:
  type: time_optimal
  path: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
  limits: {tau: 1000.0}
  grid: 400
initial: {offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 1000.0, horizon: 20, step: 0.005}
