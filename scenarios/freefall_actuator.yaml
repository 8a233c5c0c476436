# SRSPM free fall in the extended model mapped to actuator space (report section 6.1.1, Fig. 5.2).
# The passive and task coordinates come from Newton-Raphson root tracking of the leg lengths.
# As the platform nears the base plane, J_d (the loop closures' Jacobian in x, phi, psi)
# loses rank: a gain-type singularity. The run stops when rcond(J_d) drops below the
# threshold and reports the time, the pose and the measure.
name: freefall_actuator
kind: free_fall
description: SRSPM free fall in actuator space, stopping at the gain-type singularity
model: srspm
space: actuator
duration: 1.0
output_steps: 100
initial:
  x: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
integrator:
  method: rkf45
  rtol: 1.0e-10
  atol: 1.0e-12
tracker: newton
kinematics:
  tol: 1.0e-12
  max_iter: 25
singularity:
  measure: rcond
  threshold: 1.0e-3
