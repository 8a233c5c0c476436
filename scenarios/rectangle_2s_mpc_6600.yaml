# The rectangle with the MPC allowed the peak leg force computed torque spends on it (6.6 kN in
# rectangle_2s) and a faster unconstrained plan (omega_n 150 rad/s): it turns the corners it sees
# coming within that force, where computed torque reacts to them.
name: rectangle_2s_mpc_6600
kind: tracking
description: SRSPM rectangle in 2 s, MPC (omega_n 150 rad/s) within computed torque's own 6.6 kN peak
model: srspm
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 6609.0, natural_frequency: 150.0}
