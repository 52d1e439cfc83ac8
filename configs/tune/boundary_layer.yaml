# Robust gains for the boundary-layer SMC (eqs. 72 and 77): lambda per joint, K, phi
# and A, over the whole published tolerance box of the plant with the paper's 40 %
# band-limited noise on the joint torques (configs/step_noise.yaml). The objective is
# the steady tracking under the noise plus a small price on torque variation (the
# chattering the boundary layer exists to remove), as the worst 20 % of the samples
# (CVaR 0.8): gains that hold on the bad plants, not only on the average one.
# The held-out check runs the tuned gains and the paper's data1 gains (the base's)
# on 32 fresh plants and noise seeds.
# Budget: 25 generations of 12 candidates (300 evaluations; 4,864 runs of 10 s with
# the check): about 35 s on 2 cores (python benchmarks/tune.py).
name: boundary_layer
base: ../step_noise.yaml
parameters:
  controller.lambda: {low: [1, 2, 2], high: [30, 60, 60], scale: log, per_joint: true}
  controller.K: {low: 3, high: 300, scale: log}
  controller.phi: {low: 0.01, high: 1.0, scale: log}
  controller.A: {low: 0, high: 100}
objective:
  terms: {ss_rms_error: 1.0, tv_rate: 1.0e-5}
  aggregate: {cvar: 0.8}
constraints:
  overshoot: 10        # % of the step, any joint
  peak_torque: 1000    # N m, any joint
monte_carlo:
  samples: 16
  seed: 1
  plant: true
  noise: true
optimizer:
  method: cmaes
  population: 12
  generations: 25
  seed: 0
held_out:
  samples: 32
  seed: 1001
  baseline_label: data1
