# Where does sampled computed torque lose the circle? K_p from 500 to 128,000 1/s^2 (K_d = 2 sqrt(K_p),
# critically damped) against the control rate from 50 Hz to 2 kHz, on the SRSPM circle of report 7.2.1.
# The heat map carries python-control's prediction of the sampled loop's stability boundary.
name: gains_vs_rate
description: SRSPM circle, computed torque, K_p (critically damped) against the control rate
base: ../circle.yaml
set: {controller.kd: null}        # K_d from its default, 2 sqrt(K_p)
grid:
  controller.kp: {logspace: [500, 128000, 9]}     # 500, 1000, 2000, ..., 128000
  controller.rate: [50, 100, 200, 500, 1000, 2000]
metrics: [max_error_after_settle_m, rms_error_m, peak_tau, clip_count]
