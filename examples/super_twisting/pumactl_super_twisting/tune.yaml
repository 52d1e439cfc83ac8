# A small robust tuning of the super-twisting gains (CMA-ES over the tolerance box with
# the noise): pumactl tune <this file>.
name: super_twisting_tune
base: step.yaml
parameters:
  controller.k1: {low: 20, high: 200, scale: log}
  controller.k2: {low: 200, high: 3000, scale: log}
objective:
  terms: {ss_rms_error: 1.0, tv_rate: 1.0e-5}
  aggregate: mean
constraints:
  peak_torque: 600
monte_carlo:
  samples: 2
  seed: 1
  plant: true
  noise: true
optimizer:
  method: cmaes
  population: 6
  generations: 2
  seed: 0
held_out:
  samples: 4
  seed: 1001
