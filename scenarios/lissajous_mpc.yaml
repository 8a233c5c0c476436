# Report section 7.2.2's Lissajous curve under model-predictive control at 1 kHz.
name: lissajous_mpc
kind: tracking
description: SRSPM Lissajous curve under MPC at 1 kHz, legs limited to 5,000 N
model: srspm
duration: 3.14
trajectory:
  type: lissajous
  amplitude: [0.4, 0.2, 0.133]
  frequency: [2.0, 8.0, 4.0]
  phase: [1.5707963267948966, 0.0, 1.5707963267948966]
  centre: [0.0, 0.0, 1.0]
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {type: mpc, rate: 1000.0, tau_limit: 5000.0}
