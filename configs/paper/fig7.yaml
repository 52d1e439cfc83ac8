# Fig. 7: disturbance rejection. The 40 % band-limited noise (torque, Ts = 0.1 s),
# and model mismatch: the plant at the upper corner of the published tolerance
# box while every controller's model stays nominal. 20 noise seeds per controller.
name: fig7
base: ../step_noise.yaml
set:
  plant.uncertainty: {mode: corner, corner: upper}
grid:
  controller:
    - {type: boundary_layer}
    - {type: fuzzy_smc}
    - {type: fuzzy_smc, model_free: true}
monte_carlo:
  samples: 20
  seed: 7
  noise: true
