# 6-PUS rest-to-rest heave from z = 0.9 m to 1.2 m within 0.8 g: the slider forces by inverse
# dynamics. With vertical rails the six forces at rest sum to the whole weight (202.09 N).
name: heave_pus6
kind: inverse_dynamics
description: 6-PUS rest-to-rest heave 0.9 -> 1.2 m within 0.8 g; slider forces by inverse dynamics
model: pus6
trajectory:
  type: rest_to_rest
  start: [0.0, 0.0, 0.9, 0.0, 0.0, 0.0]
  end: [0.0, 0.0, 1.2, 0.0, 0.0, 0.0]
  profile: quintic
max_acceleration_g: 0.8
samples: 301
