# Monte Carlo over the plant's published tolerances and over noise seeds, with
# the controller's model nominal: how much does model mismatch cost?
name: robustness
base: ../step_noise.yaml
monte_carlo:
  samples: 200
  seed: 2
  plant: true
  plant_fraction: 1.0
  noise: true
