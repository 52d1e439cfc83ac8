# The Monte Carlo sweep `pumactl hdl-ranges` runs by default to propose the FPGA
# datapath's signal ranges (hdl.ranges): the paper's 40 % band-limited noise on the
# step, plant constants anywhere in the published tolerance box, a noise seed and
# an initial position per sample. hdl-ranges applies it to the config it is given
# (the base below is the default, configs/fpga.yaml).
name: hdl_ranges
base: ../fpga.yaml
set:
  disturbance: {type: band_limited_noise, sample_time: 0.1, relative_amplitude: 0.4,
                reading: sigma, amplitude: 37.2, inject: torque}
monte_carlo:
  samples: 256
  seed: 7
  plant: true
  noise: true
  q0: {low: [-0.1, -0.1, -0.1], high: [0.1, 0.1, 0.1]}
