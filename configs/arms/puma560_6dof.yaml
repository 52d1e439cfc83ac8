# The full 6-DOF PUMA 560 (Corke and Armstrong-Helouvry's parameters, as Robotics
# Toolbox carries them: pumactl arm puma560_6dof) under the boundary-layer SMC, a
# quintic move of every joint through a via point. The wrist's gains are a tenth of
# the arm's: its links and rotors are that much lighter (M's diagonal at q = 0: 3.96,
# 4.46, 0.94 kg m^2 for joints 1 to 3, 0.19 to 0.20 for the wrist), and the same K
# would chatter it.
name: puma560_6dof
plant:
  arm: puma560_6dof
trajectory:
  type: quintic            # from rest to rest through a via point, stopping there
  start: [0, 0, 0, 0, 0, 0]
  via: [[0.4, 0.5, -0.2, -0.3, 0.3, 0.4]]
  via_times: [1.0]
  final: [0.8, 0.6, -0.8, 0.5, 0.6, 0.8]
  duration: 2.5
controller:
  type: boundary_layer
  lambda: [8, 8, 8, 10, 10, 10]
  K: [20, 20, 10, 2, 2, 2]
  A: [40, 40, 20, 4, 4, 4]
  phi: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
sim:
  duration: 4.0
