# Model mismatch: the plant's platform carries 20 % more mass and inertia than the
# controller's model believes. Computed torque no longer cancels the dynamics exactly;
# the error stays bounded and the summary reports it.
name: circle_payload_mismatch
kind: tracking
description: circle with the plant's payload (platform mass and inertia) 20 % above the controller's model
model: srspm
duration: 1.57
trajectory: {type: circle, centre: [0.0, 0.0, 1.0], radius: 0.4, period: 1.57}
initial: {offset: [0.02, 0.02, 0.02, 0.0, 0.0, 0.0]}
controller: {space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}
plant:
  model_overrides:
    platform: {mass: 0.244068, inertia: [1.406064, 1.406064, 2.81172]}
