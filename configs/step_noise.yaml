# configs/step.yaml plus the paper's disturbance: band-limited white noise,
# "40 % relative to the input signal amplitude", sample time 0.1 s, injected
# as joint torque. Reading "sigma": standard deviation 0.4 x A, with A = 37.2 N m
# (|g1|, the gravity-torque scale of joint 2), so sigma = 14.88 N m per joint.
name: step_noise
seed: 0
trajectory:
  type: step
  start: [0.0, 0.0, 0.0]
  final: [1.0, 1.0, 1.0]
disturbance:
  type: band_limited_noise
  sample_time: 0.1
  relative_amplitude: 0.4
  reading: sigma
  amplitude: 37.2
  inject: torque
controller:
  type: boundary_layer
  lambda: [3, 6, 6]
  K: 30
  phi: 0.1
  A: 30
  rate: 1000
sim:
  duration: 10.0
