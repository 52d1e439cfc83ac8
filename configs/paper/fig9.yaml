# Fig. 9: chattering. Torque under the 40 % noise, classical SMC (sgn) against the
# boundary layer and the adaptive fuzzy-estimator SMC; nominal plant.
name: fig9
base: ../step_noise.yaml
grid:
  controller:
    - {type: smc}
    - {type: boundary_layer}
    - {type: fuzzy_smc}
keep_series: all
