# The super-twisting SMC on the paper's step with measurement noise (pumactl run
# $(python -c "import pumactl_super_twisting, pathlib; print(pathlib.Path(pumactl_super_twisting.__file__).parent / 'step.yaml')")).
name: super_twisting_step
controller:
  type: super_twisting
  rate: 1000.0
  lambda: [5.0, 8.0, 8.0]
  k1: [60.0, 100.0, 40.0]
  k2: [1000.0, 2000.0, 800.0]
disturbance:
  type: band_limited_noise
sim:
  duration: 2.0
