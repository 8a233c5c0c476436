# The 6-RSS circle with its 200 kg platform off the model by up to +-30 %, at three control rates:
# how much of the computed-torque accuracy does the rate buy back when the payload is wrong?
name: rss6_payload_rate
description: 6-RSS circle, computed torque, platform mass +-30 % off the model at 250, 500 and 1000 Hz
base: ../circle_rss6.yaml
grid:
  controller.rate: [250, 500, 1000]
random:
  samples: 20
  seed: 7
  keys:
    plant.model_overrides.platform.mass: {distribution: uniform, low: -0.3, high: 0.3, relative: true}
metrics: [max_error_after_settle_m, rms_error_m, peak_tau]
