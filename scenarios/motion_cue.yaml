# Motion cueing: the SRSPM as a motion platform, all six coordinates moving at once.
# +-8 deg roll, +-6 deg pitch, +-10 deg yaw, +-5 cm heave and +-10 cm surge at 0.5 to 1.7 Hz about
# z = 1.1 m; orientation composed as R = Rz(yaw) Ry(pitch) Rx(roll). Actuator-space computed
# torque at 1 kHz from a start 1 cm off.
name: motion_cue
kind: tracking
description: SRSPM 6-DOF motion cue (roll, pitch, yaw, heave, surge at 0.5-1.7 Hz) with computed torque
model: srspm
duration: 4.0
settle_time: 0.2
trajectory:
  type: sinusoid
  centre: [0.0, 0.0, 1.1]
  orientation_rpy_deg: [0.0, 0.0, 0.0]
  amplitude: [0.1, 0.0, 0.05, 8.0, 6.0, 10.0]      # m, m, m, deg, deg, deg
  frequency: [0.7, 0.0, 1.7, 0.5, 0.9, 1.1]        # Hz
  phase: [0.0, 0.0, 1.5707963, 0.0, 0.7, 1.9]      # rad
initial: {offset: [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]}
controller: {type: computed_torque, space: actuator, kp: 2000.0, rate: 1000.0}
