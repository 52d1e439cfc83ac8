# Baseline: PD plus gravity compensation on the step, no disturbance.
# Kp = Kd = 30 are the gains the paper quotes ("Kp = Kv = Ki = 30").
name: pd_gravity
seed: 0
trajectory:
  type: step
  start: [0.0, 0.0, 0.0]
  final: [1.0, 1.0, 1.0]
controller:
  type: pd_gravity
  Kp: 30
  Kd: 30
  rate: 1000
sim:
  duration: 10.0
