# Report section 7.2.1: circle of radius 0.4 m about (0, 0, 1), one turn in 1.57 s, c = 0.
# Starts at rest 2 cm off the path in x, y and z (a 5 cm start leaves ~1e-4 m of the
# decaying transient at exactly t = 0.2 s; the sampled-control error itself is ~1e-5 m).
name: circle
kind: tracking
description: SRSPM tracks a 0.4 m circle in 1.57 s with actuator-space computed torque at 1 kHz
model: srspm
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
