# circle_electric.yaml with the controller's friction compensation off: the same machine, the same
# gains; the seals' and screws' friction now goes uncorrected (the figure the literature reports: an
# error many times the compensated one).
name: circle_electric_uncompensated
kind: tracking
description: the electric SRSPM circle with the same controller, friction not compensated
model: srspm_electric
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0, friction_compensation: false}
sensors: {encoder_counts_per_rev: 4096, delay_periods: 0}
