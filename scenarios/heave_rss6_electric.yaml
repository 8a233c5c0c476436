# The 6-RSS heave of heave_rss6.yaml on the electric 6-RSS (geared servo motors, models/rss6_electric.yaml):
# the crank torques now hold the rotors' reflected inertia and the gearbox friction, and the summary gives
# what each motor must give through its gear: motor torque, current (against its limit) and speed.
name: heave_rss6_electric
kind: inverse_dynamics
description: electric 6-RSS rest-to-rest heave 0.3 -> 0.4 m within 0.8 g; motor torques and currents through the gears
model: rss6_electric
trajectory:
  type: rest_to_rest
  start: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
  end: [0.0, 0.0, 0.4, 0.0, 0.0, 0.0]
  profile: quintic
max_acceleration_g: 0.8
samples: 301
outputs: {plots: true, configurations: 4}
