# The 6-RSS circle (5 cm at z = 0.35 m in 1 s) under model-predictive control with the crank torques
# limited to 600 N m, below the 914 N m computed torque needs at the start: planned within the limit.
name: circle_rss6_mpc
kind: tracking
description: 6-RSS circle under MPC at 1 kHz with crank torques limited to 600 N m (hard)
model: rss6
duration: 1.0
trajectory: {type: circle, centre: [0.0, 0.0, 0.35], radius: 0.05, period: 1.0}
initial: {offset: [0.005, 0.005, 0.005, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 600.0}
