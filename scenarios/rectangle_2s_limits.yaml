# Report section 7.3's rectangle with the legs limited to 1,000 N: computed torque reacts, clips at the
# corners (where it needs up to 6.6 kN) and winds up. Compare rectangle_2s_mpc: the same limit, planned.
name: rectangle_2s_limits
kind: tracking
description: SRSPM rectangle in 2 s, computed torque with leg forces clipped at 1,000 N
model: srspm
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0, tau_limit: 1000.0}
