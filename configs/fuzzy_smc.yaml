# The paper's MIMO adaptive fuzzy-estimator SMC (eqs. 91-95) with the nominal
# model, on the step. F1(q, qd), F2(q, qdd_r), F3(q, qdd): 5 triangular sets per
# input, 25 rules per estimator and joint (75 per joint).
name: fuzzy_smc
seed: 0
trajectory: {type: step, start: [0, 0, 0], final: [1, 1, 1]}
controller:
  type: fuzzy_smc
  model_free: false
  lambda: [3, 6, 6]
  KD: 30
  W: 30
  phi: 0.1
  Gamma: 50
  sigma: 0.0
  theta_max: 200
  fuzzy: {sets: 5, membership: triangular}
  accel_cutoff: 20
sim: {duration: 10.0}
