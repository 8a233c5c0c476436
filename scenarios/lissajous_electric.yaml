# The report's 3-D Lissajous curve (lissajous.yaml) on the SRSPM with electric cylinders
# (models/srspm_electric.yaml): computed torque that knows its machine (rotors in its model, friction
# compensated), 4,096-count encoders on the motors. The identification notebook tracks it with the
# nominal, the identified and the true model of a machine that differs from the catalogue.
name: lissajous_electric
kind: tracking
description: electric SRSPM tracks the report's Lissajous curve; computed torque with friction compensation, motor encoders
model: srspm_electric
duration: 3.14
settle_time: 0.5
trajectory:
  type: lissajous
  amplitude: [0.4, 0.2, 0.133]
  frequency: [2.0, 8.0, 4.0]
  phase: [1.5707963267948966, 0.0, 1.5707963267948966]
  centre: [0.0, 0.0, 1.0]
initial: {offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0, friction_compensation: true}
sensors: {encoder_counts_per_rev: 4096, delay_periods: 0}
