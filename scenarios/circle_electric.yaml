# The circle of circle.yaml on the SRSPM with electric cylinders (models/srspm_electric.yaml): 59 kg of
# rotor inertia reflected onto each leg, seal and screw friction with a Stribeck peak, a 1 kHz current
# loop and a 20 A current limit, a 4,096-count encoder on each motor shaft. The computed-torque
# controller knows its machine: its model is the same, so it holds the rotors in its mass matrix and
# adds the friction at the measured leg rates (friction_compensation).
name: circle_electric
kind: tracking
description: electric SRSPM tracks the 0.4 m circle; computed torque with friction compensation, encoders on the motors
model: srspm_electric
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0, friction_compensation: true}
sensors: {encoder_counts_per_rev: 4096, delay_periods: 0}
