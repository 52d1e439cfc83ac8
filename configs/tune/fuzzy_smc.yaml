# Gains of the paper's own controller, the MIMO adaptive fuzzy-estimator SMC
# (eqs. 91 to 95): K_D, W, phi and the adaptation gain Gamma, over the tolerance box
# with the 40 % noise, the same objective as boundary_layer.yaml. The held-out check
# compares them with the shipped configs/fuzzy_smc.yaml gains.
# Budget: 20 generations of 10 (200 evaluations; 2,464 runs of 10 s with the check):
# about 25 s on 2 cores.
name: fuzzy_smc
base: ../step_noise.yaml
set:
  controller:
    type: fuzzy_smc
    lambda: [3, 6, 6]
    KD: 30
    W: 30
    phi: 0.1
    Gamma: 50
    theta_max: 200
    fuzzy: {sets: 5, membership: triangular}
parameters:
  controller.KD: {low: 1, high: 300, scale: log}
  controller.W: {low: 1, high: 300, scale: log}
  controller.phi: {low: 0.01, high: 1.0, scale: log}
  controller.Gamma: {low: 1, high: 1000, scale: log}
objective:
  terms: {ss_rms_error: 1.0, tv_rate: 1.0e-5}
  aggregate: {cvar: 0.8}
constraints:
  overshoot: 10
  peak_torque: 1000
monte_carlo:
  samples: 12
  seed: 1
  plant: true
  noise: true
optimizer:
  method: cmaes
  population: 10
  generations: 20
  seed: 0
held_out:
  samples: 32
  seed: 1001
  baseline_label: fuzzy_smc.yaml gains
