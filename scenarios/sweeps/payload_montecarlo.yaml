# How does the circle's tracking error spread when the plant is not the model? The platform's mass and
# inertia within +-30 %, the legs' masses within +-10 % (uniform), with noisy leg sensors; the controller
# keeps the nominal model (report 7.2.1's gains and rate).
name: payload_montecarlo
description: SRSPM circle under computed torque with the plant's payload and legs off the model, noisy sensors
base: ../circle.yaml
set:
  plant.noise_std: 1.0e-6         # [m] on leg lengths, [m/s] on their rates; each point its own seed
random:
  samples: 200
  seed: 2026
  keys:
    plant.model_overrides.platform.mass: {distribution: uniform, low: -0.3, high: 0.3, relative: true}
    plant.model_overrides.platform.inertia: {distribution: uniform, low: -0.3, high: 0.3, relative: true}
    plant.model_overrides.cylinder.mass: {distribution: uniform, low: -0.1, high: 0.1, relative: true}
    plant.model_overrides.piston.mass: {distribution: uniform, low: -0.1, high: 0.1, relative: true}
metrics: [max_error_after_settle_m, rms_error_m, max_orientation_error_after_settle_rad, peak_tau]
