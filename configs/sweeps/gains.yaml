# lambda x K grid on the noisy step (the paper's Table 3 axes, and more).
name: gains
base: ../step_noise.yaml
grid:
  controller.lambda: [[3, 6, 6], [10, 20, 20], [30, 60, 60]]
  controller.K: [10, 30, 100, 300]
monte_carlo:
  samples: 5
  seed: 1
  noise: true
