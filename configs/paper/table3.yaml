# Table 3 of the paper: the three gain sets of the SMC (boundary layer), step, no
# disturbance, nominal plant and model, under both readings of the law: the paper
# prints "- A s" in eqs. 65/72 but gives no value for A, so A = 0 (the term absent)
# and A = 30 (the project's default) both run.
name: table3
base: ../step.yaml
grid:
  controller.A: [0, 30]
zip:
  controller.lambda: [[3, 6, 6], [30, 60, 60], [3, 6, 6]]
  controller.K: [30, 30, 300]
  controller.phi: [0.1, 0.1, 0.1]
