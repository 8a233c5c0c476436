# Report section 7.2.1's circle under model-predictive control, no effort limit near: it tracks like
# computed torque (the unconstrained plan is computed torque's LQR counterpart) with a 0.1 s preview.
name: circle_mpc
kind: tracking
description: SRSPM circle (0.4 m in 1.57 s) under MPC at 1 kHz, legs limited to 5,000 N
model: srspm
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 5000.0}
