# The Monte Carlo that pumactl hdl-ranges runs the fixed-point datapath over: the
# plant's tolerance box and the noise (pumactl hdl-ranges fpga.yaml --sweep <this file>).
name: super_twisting_ranges
base: fpga.yaml
monte_carlo:
  samples: 8
  seed: 7
  plant: true
  noise: true
set:
  disturbance: {type: band_limited_noise}
