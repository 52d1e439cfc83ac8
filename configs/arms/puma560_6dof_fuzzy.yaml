# The 6-DOF PUMA 560 under the paper's fuzzy-estimator SMC (three estimators per joint,
# the model term of the controller's nominal model), the move of puma560_6dof.yaml.
name: puma560_6dof_fuzzy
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
  type: fuzzy_smc
  lambda: [8, 8, 8, 10, 10, 10]
  KD: [40, 40, 20, 4, 4, 4]
  W: [20, 20, 10, 2, 2, 2]
  phi: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
  Gamma: [50, 50, 50, 5, 5, 5]
sim:
  duration: 4.0
