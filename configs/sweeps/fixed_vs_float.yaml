# The bit-true fixed-point controller against the float one over the plant's
# tolerance box: the same 64 Monte Carlo draws (plant constants uniform within the
# published tolerances, a noise seed each) under both arithmetics, so every pair of
# runs differs only in the arithmetic (common random numbers). The fixed-point runs
# are the exported design's integer datapath, bit for bit, in the compiled loop.
#   pumactl sweep configs/sweeps/fixed_vs_float.yaml
# aggregate.json then holds both groups; summary.csv pairs them by sample.
name: fixed_vs_float
base: ../fpga.yaml
set:
  sim.duration: 5.0
  disturbance: {type: band_limited_noise, sample_time: 0.1, relative_amplitude: 0.4,
                reading: sigma, amplitude: 37.2, inject: torque}
grid:
  controller.arithmetic: [float, fixed]
monte_carlo:
  samples: 64
  seed: 21
  plant: true
  noise: true
keep_series: none
