# Fig. 5: SMC against the adaptive MIMO fuzzy-estimator SMC, step tracking, no
# disturbance, nominal plant. Every controller of the project runs, so that
# each one's tracking of the step is on record.
name: fig5
base: ../step.yaml
grid:
  controller:
    - {type: boundary_layer}
    - {type: smc}
    - {type: fuzzy_smc}
    - {type: fuzzy_smc, model_free: true}
    - {type: boundary_layer, tuning: {enabled: true}}
    - {type: pd_gravity}
    - {type: computed_torque}
keep_series: all
