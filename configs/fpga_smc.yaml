# The SMC-only datapath built to the paper's five FPGA figures (610 LUTs, 27 MULT18X18,
# 397 registers, 63.29 MHz, 0.1 us): the same control law as configs/fpga.yaml
# without the fuzzy estimators, tau = -(K_D s + W sat(s/phi)), with the paper's data1
# gains baked in.
#   pumactl export-vhdl configs/fpga_smc.yaml
#   pumactl run configs/fpga_smc.yaml --set controller.arithmetic=fixed
name: fpga_smc
seed: 0
trajectory: {type: step, start: [0, 0, 0], final: [1, 1, 1]}
controller:
  type: fuzzy_smc
  model_free: true
  arithmetic: float
  lambda: [3, 6, 6]
  KD: 30
  W: 30
  phi: 0.1
  estimators: []
  fuzzy: {sets: 5, membership: triangular}
  rate: 1000
sim: {duration: 10.0}
hdl:
  word_length: 16          # 16 bits: eight 48-bit register ranks fit the 397 registers
  gain_word_length: 16
  architecture: parallel   # one datapath per joint: 4 MULT18X18 each
  pipeline: operands       # registers where the MULT18X18SIO has them: operands, product
  inputs: held             # no input registers: the host holds the inputs for the sample
  rounding: floor          # a narrowing drops bits: no rounding adder
  gains: constant
  device: xa3s1600e
  # the ranges of configs/fpga.yaml (proposed there by pumactl hdl-ranges)
  ranges: {q: 3.2, qd: 7.08, s: 8.25, tau: 285.0, qdd: 191.0, qdd_raw: 289.0, adapt: 0.413}
