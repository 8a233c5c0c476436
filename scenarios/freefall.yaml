# SRSPM free fall in the extended model mapped to task space (docs/conventions.md, report Fig. 5.1).
# The task-space model needs no root finding and passes through the base plane.
name: freefall
kind: free_fall
description: SRSPM falls from rest at x = (0, 0, 1.1, 0, 0, 0) for 1 s, tau = 0, task space
model: srspm
space: task
duration: 1.0
output_steps: 100
initial:
  x: [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]
  xdot: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
integrator:
  method: rkf45
  rtol: 1.0e-10
  atol: 1.0e-12
