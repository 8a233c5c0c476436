# The rectangle under the same 1,000 N leg-force limit as rectangle_2s_limits, with model-predictive
# control: 20 steps (1 ms, then 5 ms: a 0.1 s preview), efforts planned within the limit, re-planned at 1 kHz.
name: rectangle_2s_mpc
kind: tracking
description: SRSPM rectangle in 2 s, MPC with the leg forces limited to 1,000 N (hard)
model: srspm
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 1000.0, horizon: 20, step: 0.005}
