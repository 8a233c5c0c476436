# The report's Lissajous curve (lissajous.yaml's geometry, one 3.14 s period of it) timed as fast as 1 kN per
# leg allows, from rest to rest, and tracked by computed torque at 1 kHz from rest on the path.
name: lissajous_time_optimal
kind: tracking
description: SRSPM Lissajous curve at the fastest timing within 1 kN per leg, computed torque
model: srspm
trajectory:
  type: time_optimal
  path:
    type: lissajous
    amplitude: [0.4, 0.2, 0.133]
    frequency: [2.0, 8.0, 4.0]
    phase: [1.5707963267948966, 0.0, 1.5707963267948966]
    centre: [0.0, 0.0, 1.0]
    duration: 3.14
  limits: {tau: 1000.0}
  grid: 400
initial: {offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
