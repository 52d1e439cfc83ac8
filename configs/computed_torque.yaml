# Baseline: computed torque (feedback linearisation) on the step, no disturbance.
# Kp = 100 1/s^2 and Kd = 20 1/s: every joint error is a critically damped
# second-order system with omega_n = 10 rad/s.
name: computed_torque
seed: 0
trajectory:
  type: step
  start: [0.0, 0.0, 0.0]
  final: [1.0, 1.0, 1.0]
controller:
  type: computed_torque
  Kp: 100
  Kd: 20
  rate: 1000
sim:
  duration: 10.0
