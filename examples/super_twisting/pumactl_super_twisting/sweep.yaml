# A small Monte Carlo sweep of the super-twisting gains over the plant's tolerance box
# with the noise (pumactl sweep <this file>); exit 3 if a run diverges or breaks a bound.
name: super_twisting_sweep
base: step.yaml
grid:
  controller.k1: [[60, 100, 40], [120, 200, 80]]
monte_carlo:
  samples: 3
  seed: 11
  plant: true
  noise: true
bounds:
  ss_error: 0.02
