# The reference circle (scenarios/circle.yaml) on the SRSPM as built (models/srspm_as_built.yaml): a
# general geometry, every attachment point off the hexagons, one leg heavier. The controller's model is
# the machine's own file, so the error after settling is that of the ideal SRSPM.
name: circle_as_built
kind: tracking
description: the SRSPM as built (measured attachment points, one heavier leg) tracks the 0.4 m circle at 1 kHz
model: srspm_as_built
duration: 1.57
settle_time: 0.2
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
