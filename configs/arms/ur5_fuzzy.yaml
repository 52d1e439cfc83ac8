# The UR5 under the fuzzy-estimator SMC, the move of ur5.yaml; the wrist's gains are
# small for the reason ur5.yaml gives.
name: ur5_fuzzy
plant:
  arm: ur5
trajectory:
  type: quintic
  start: [0, -1.2, 1.2, 0, 0, 0]
  final: [0.8, -0.6, 0.6, -0.5, 0.6, 0.8]
  duration: 2.0
controller:
  type: fuzzy_smc
  lambda: [8, 8, 8, 10, 10, 10]
  KD: [20, 20, 10, 2, 0.5, 0.02]
  W: [10, 10, 5, 0.5, 0.1, 0.01]
  phi: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
  Gamma: [20, 20, 20, 1, 0.2, 0.01]
sim:
  duration: 4.0
