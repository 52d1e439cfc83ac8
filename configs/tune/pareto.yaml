# Tracking against chattering: the boundary-layer SMC's trade-off between the steady
# tracking error under the 40 % noise and the torque's total variation, as a Pareto
# front (NSGA-II), over the tolerance box. best.yaml is the front's compromise
# point; pareto.csv lists every non-dominated gain set.
# Budget: 15 generations of 40 (600 evaluations; 4,864 runs of 10 s with the check):
# about 35 s on 2 cores.
name: pareto
base: ../step_noise.yaml
parameters:
  controller.lambda: {low: [1, 2, 2], high: [30, 60, 60], scale: log, per_joint: true}
  controller.K: {low: 3, high: 300, scale: log}
  controller.phi: {low: 0.01, high: 1.0, scale: log}
objective:
  terms: [ss_rms_error, tv_rate]
  aggregate: mean
constraints:
  overshoot: 10
  peak_torque: 1000
monte_carlo:
  samples: 8
  seed: 1
  plant: true
  noise: true
optimizer:
  method: auto        # several objectives: NSGA-II
  population: 40
  generations: 15
  seed: 0
held_out:
  samples: 32
  seed: 1001
