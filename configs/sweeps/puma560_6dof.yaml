# A sweep on the full 6-DOF PUMA 560 (configs/arms/puma560_6dof.yaml): the boundary
# layer's width against torque noise on every joint (2 % of each joint's gravity-scale
# amplitude: 37.2 N m for the arm's joints, 2 N m for the wrist's), 3 noise seeds each.
name: puma560_6dof
base: ../arms/puma560_6dof.yaml
set:
  sim.duration: 2.0
  disturbance:
    type: band_limited_noise
    sample_time: 0.1
    relative_amplitude: 0.02
    reading: sigma
    amplitude: [37.2, 37.2, 37.2, 2.0, 2.0, 2.0]
    inject: torque
grid:
  controller.phi: [0.1, 0.2]
monte_carlo:
  samples: 3
  seed: 11
  noise: true
bounds:
  rms_error: 0.05    # rad, overall (the runs measure 0.011 to 0.012)
