# Report section 7.3: a 1.0 m x 0.5 m rectangle about (0, 0, 1) at constant speed, once in 2 s.
# The corners are velocity jumps: the error peaks there and decays between corners.
name: rectangle_2s
kind: tracking
description: SRSPM tracks a 1.0 m x 0.5 m rectangle at constant speed in 2 s
model: srspm
duration: 2.0
trajectory: {type: rectangle, centre: [0.0, 0.0, 1.0], size: [1.0, 0.5], period: 2.0}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
