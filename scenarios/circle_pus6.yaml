# 6-PUS tracking through the same computed-torque code as the other mechanisms: a 10 cm circle at
# z = 1.0 m in 1 s, actuator-space computed torque at 1 kHz.
name: circle_pus6
kind: tracking
description: 6-PUS tracks a 10 cm circle at z = 1.0 m in 1 s, actuator-space computed torque at 1 kHz
model: pus6
duration: 1.0
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.1, period: 1.0}
initial: {offset: [0.005, 0.005, 0.005, 0.0, 0.0, 0.0]}
controller: {type: computed_torque, space: actuator, kp: 2000.0, rate: 1000.0}
