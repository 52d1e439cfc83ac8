# Classical SMC with sgn(s) (paper eq. 65), data1 gains, on the step: it
# tracks, and its torque chatters at the sample rate. Compare configs/step.yaml.
name: smc
seed: 0
trajectory:
  type: step
  start: [0.0, 0.0, 0.0]
  final: [1.0, 1.0, 1.0]
controller:
  type: smc
  lambda: [3, 6, 6]
  K: 30
  A: 30
  rate: 1000
sim:
  duration: 10.0
