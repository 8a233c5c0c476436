# The 6-RSS heave of heave_rss6 (z = 0.3 m to 0.4 m, rest to rest, level), timed as fast as the cranks allow
# within 634 N m each: the peak crank torque of heave_rss6's quintic move in the 0.271 s its 0.8 g rule picks.
# The geometry is the straight segment at constant speed (two waypoints, natural ends: a regular
# parametrisation of the path); the time_optimal trajectory times it from rest to rest under the exact
# closed-chain inverse dynamics, braking and accelerating at the limit instead of following the quintic's shape.
name: heave_rss6_time_optimal
kind: inverse_dynamics
description: 6-RSS rest-to-rest heave 0.3 -> 0.4 m as fast as 634 N m per crank allows (the 0.8 g heave's peak)
model: rss6
trajectory:
  type: time_optimal
  path:
    type: waypoints
    points: [[0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0]]
    boundary: natural
  limits: {tau: 634.387714691788}
  grid: 400
samples: 301
outputs: {plots: true, configurations: 4}
