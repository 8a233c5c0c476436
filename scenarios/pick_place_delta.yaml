# The Delta's standard pick-and-place stroke: 25 mm up, 305 mm across, 25 mm down (the corners rounded
# by a C2 spline through seven waypoints: 25.1 mm high, 305.7 mm long), timed as fast as the motors allow (20 N m, 10 rad/s each)
# with 5 % of each limit left to the feedback, and tracked by actuator-space computed torque at 5 kHz,
# clipped at the motors' 20 N m. The plate holds its orientation by its parallelograms; the task is x, y, z.
name: pick_place_delta
kind: tracking
description: Delta robot 25/305/25 mm pick-and-place stroke, time-optimal within 20 N m and 10 rad/s, computed torque at 5 kHz
model: delta
trajectory:
  type: time_optimal
  path:
    type: waypoints
    points:                       # [t, x, y, z, roll, pitch, yaw] [s, m, deg]: the stroke's geometry
      - [0.0, -0.1525, 0.0, -0.85, 0.0, 0.0, 0.0]
      - [0.08, -0.152, 0.0, -0.835, 0.0, 0.0, 0.0]
      - [0.2, -0.13, 0.0, -0.8255, 0.0, 0.0, 0.0]
      - [0.5, 0.0, 0.0, -0.825, 0.0, 0.0, 0.0]
      - [0.8, 0.13, 0.0, -0.8255, 0.0, 0.0, 0.0]
      - [0.92, 0.152, 0.0, -0.835, 0.0, 0.0, 0.0]
      - [1.0, 0.1525, 0.0, -0.85, 0.0, 0.0, 0.0]
  limits: {tau: 20.0, actuator_speed: 10.0}
  headroom: 0.05                  # planned within 19 N m and 9.5 rad/s: the feedback has 1 N m to correct with
  grid: 400
initial: {offset: [0.0, 0.0, 0.0]}
controller: {type: computed_torque, space: actuator, natural_frequency: 250.0, rate: 5000.0, tau_limit: 20.0}
