# 6-RSS tracking through the same computed-torque code as the SRSPM: a 5 cm circle at z = 0.35 m.
name: circle_rss6
kind: tracking
description: 6-RSS tracks a 5 cm circle at z = 0.35 m in 1 s, actuator-space computed torque at 1 kHz
model: rss6
duration: 1.0
trajectory: {type: circle, centre: [0.0, 0.0, 0.35], radius: 0.05, period: 1.0}
initial: {offset: [0.005, 0.005, 0.005, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
