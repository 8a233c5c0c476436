# 6-PUS free fall (tau = 0) from an off-centre, tilted start with rates: with vertical rails a
# fall from rest is a uniform drop, so the start moves every coordinate. The sliders fall down their
# rails; the run stays within the rails' travel and the joints' cones for its 0.3 s.
name: freefall_pus6
kind: free_fall
description: 6-PUS falls from an off-centre tilted start with rates for 0.3 s, tau = 0, task space
model: pus6
space: task
duration: 0.3
output_steps: 100
initial:
  x: [0.04, -0.03, 1.2, 0.05, -0.04, 0.03]
  xdot: [0.2, -0.1, 0.3, 0.3, -0.2, 0.4]
integrator: {method: rkf45, rtol: 1.0e-10, atol: 1.0e-12}
