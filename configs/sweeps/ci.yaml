# The CI sweep: small enough to run in well under a minute on 2 cores. It
# fails (exit 3) if any run diverges or breaks a bound below.
name: ci
base: ../step_noise.yaml
set:
  sim.duration: 3.0
grid:
  controller.K: [30, 100]
  controller.phi: [0.05, 0.1]
monte_carlo:
  samples: 3
  seed: 11
  plant: true        # constants uniform within the published tolerances
  noise: true        # a noise seed per sample
bounds:
  rms_error: 0.30    # rad, overall; dominated by the 1 rad step on a 3 s horizon (measured 0.245 to 0.254)
  ss_error: 0.02     # rad, any joint; the noise leaves a few mrad
