# Step from home (0, 0, 0) to (1, 1, 1) rad under boundary-layer SMC with the
# paper's Table 3 data1 gains. Nominal plant, nominal controller model, no noise.
name: step
seed: 0
trajectory:
  type: step
  start: [0.0, 0.0, 0.0]
  final: [1.0, 1.0, 1.0]
controller:
  type: boundary_layer
  lambda: [3, 6, 6]
  K: 30
  phi: 0.1
  A: 30
  rate: 1000
sim:
  duration: 10.0
