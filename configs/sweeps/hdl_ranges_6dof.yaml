# The Monte Carlo sweep `pumactl hdl-ranges configs/fpga_6dof.yaml --sweep
# configs/sweeps/hdl_ranges_6dof.yaml` runs to propose the 6-joint datapath's signal
# ranges (hdl.ranges): band-limited torque noise on every joint (40 % of each joint's
# gravity-scale amplitude, as the paper's noise on the 3-joint arm: 37.2 N m for the
# arm's joints, 2 N m for the wrist's), the arm's link parameters anywhere in a
# +-20 % box (plant.uncertainty: uniform; the chain's box, pumactl/plant/chain_uncertainty.py),
# a noise seed and an initial position per draw.
name: hdl_ranges_6dof
base: ../fpga_6dof.yaml
set:
  disturbance: {type: band_limited_noise, sample_time: 0.1, relative_amplitude: 0.4,
                reading: sigma, amplitude: [37.2, 37.2, 37.2, 2.0, 2.0, 2.0], inject: torque}
monte_carlo:
  samples: 256
  seed: 7
  plant: true
  plant_fraction: 0.2
  noise: true
  q0: {low: [-0.1, -0.1, -0.1, -0.1, -0.1, -0.1], high: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]}
