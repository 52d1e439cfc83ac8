# A tune on the full 6-DOF PUMA 560 (configs/arms/puma560_6dof.yaml): the boundary-layer
# SMC's sliding slope per joint (6 dimensions) and one layer width for every joint,
# against the steady tracking error and the torque's total variation, over noise seeds.
name: tune-puma560-6dof
base: ../arms/puma560_6dof.yaml
set:
  sim.duration: 2.0
  disturbance:
    type: band_limited_noise
    sample_time: 0.1
    relative_amplitude: 0.02
    reading: sigma
    amplitude: [37.2, 37.2, 37.2, 2.0, 2.0, 2.0]
    inject: torque
parameters:
  controller.lambda: {low: [2, 2, 2, 2, 2, 2], high: [30, 30, 30, 30, 30, 30], scale: log,
                      per_joint: true}
  controller.phi: {low: 0.02, high: 1.0, scale: log}
objective:
  terms: {ss_rms_error: 1.0, tv_rate: 1.0e-5}
  aggregate: mean
monte_carlo:
  samples: 2
  seed: 1
  noise: true
optimizer:
  method: cmaes
  population: 8
  generations: 3
  seed: 0
held_out:
  samples: 4
  seed: 1001
