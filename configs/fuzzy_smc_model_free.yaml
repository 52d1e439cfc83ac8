# The model-free variant: no M^, C^, G^ at all; the fuzzy estimators learn the
# whole equivalent torque (gravity included) online.
name: fuzzy_smc_model_free
seed: 0
trajectory: {type: step, start: [0, 0, 0], final: [1, 1, 1]}
controller:
  type: fuzzy_smc
  model_free: true
  lambda: [3, 6, 6]
  KD: 30
  W: 30
  phi: 0.1
  Gamma: 50
  fuzzy: {sets: 5, membership: triangular}
sim: {duration: 10.0}
