# 6-RSS heave (report section 6.3, Figs. 6.7-6.8; docs/conventions.md): the six crank torques of a
# rest-to-rest move from z = 0.3 m to 0.4 m. Without a trajectory duration the runner takes the
# shortest one whose peak vertical acceleration stays within max_acceleration_g (0.271 s for the
# quintic, 0.283 s for the cycloidal profile).
name: heave_rss6
kind: inverse_dynamics
description: 6-RSS rest-to-rest heave 0.3 -> 0.4 m within 0.8 g; crank torques by inverse dynamics
model: rss6
trajectory:
  type: rest_to_rest
  start: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
  end: [0.0, 0.0, 0.4, 0.0, 0.0, 0.0]
  profile: quintic        # or cycloidal
max_acceleration_g: 0.8
samples: 301
outputs: {plots: true, configurations: 4}
