# Table 3 of the paper: the three gain sets of the SMC (boundary layer), step,
# no disturbance, nominal plant and model.
name: table3
base: ../step.yaml
zip:
  controller.lambda: [[3, 6, 6], [30, 60, 60], [3, 6, 6]]
  controller.K: [30, 30, 300]
  controller.phi: [0.1, 0.1, 0.1]
