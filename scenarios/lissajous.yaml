# Report section 7.2.2, Table A.2: x = 0.4 sin(2t - pi/2), y = 0.2 sin(8t),
# z = 1 + 0.133 sin(4t - pi/2), c = 0, for 3.14 s, starting at rest 2 cm off the path.
name: lissajous
kind: tracking
description: SRSPM tracks the report's 3-D Lissajous curve for 3.14 s, actuator-space computed torque at 1 kHz
model: srspm
duration: 3.14
trajectory:
  type: lissajous
  amplitude: [0.4, 0.2, 0.133]
  frequency: [2.0, 8.0, 4.0]
  phase: [1.5707963267948966, 0.0, 1.5707963267948966]
  centre: [0.0, 0.0, 1.0]
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
