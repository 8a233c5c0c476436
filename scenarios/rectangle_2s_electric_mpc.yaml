# The 2 s rectangle of rectangle_2s_mpc.yaml on the SRSPM with electric cylinders: the MPC's hard
# effort bound is the drives' current limit (no tau_limit given: the model's 20 A on each motor), the
# friction at the measured rates is added to the planned efforts within that bound, and the summary
# reports the motors' peak current and speed against their limits.
name: rectangle_2s_electric_mpc
kind: tracking
description: electric SRSPM rectangle in 2 s, MPC within the drives' current limit, friction compensated
model: srspm_electric
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, horizon: 20, step: 0.005, friction_compensation: true}
sensors: {encoder_counts_per_rev: 4096}
