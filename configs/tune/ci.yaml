# The CI smoke test of `pumactl tune`: a small CMA-ES search of the boundary-layer
# gains over the tolerance box with the 40 % noise, 2 s runs. It finishes in well
# under a minute; its figures are not the ones to quote (boundary_layer.yaml is).
name: tune-ci
base: ../step_noise.yaml
set:
  sim.duration: 2.0
parameters:
  controller.lambda: {low: [1, 2, 2], high: [30, 60, 60], scale: log, per_joint: true}
  controller.K: {low: 3, high: 300, scale: log}
  controller.phi: {low: 0.01, high: 1.0, scale: log}
objective:
  terms: {ss_rms_error: 1.0, tv_rate: 1.0e-5}
  aggregate: mean
constraints:
  peak_torque: 400
monte_carlo:
  samples: 4
  seed: 1
  plant: true
  noise: true
optimizer:
  method: cmaes
  population: 8
  generations: 4
  seed: 0
held_out:
  samples: 8
  seed: 1001
