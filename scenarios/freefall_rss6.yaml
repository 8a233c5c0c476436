# 6-RSS free fall from rest at the heave start pose, tau = 0, task space (report Fig. 6.6 checks).
name: freefall_rss6
kind: free_fall
description: 6-RSS falls from rest at x = (0, 0, 0.3, 0, 0, 0), tau = 0, task space, consistency checks
model: rss6
space: task
duration: 0.3
output_steps: 100
initial:
  x: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
integrator: {method: rkf45, rtol: 1.0e-10, atol: 1.0e-12}
