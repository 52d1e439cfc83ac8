# The FPGA design `pumactl export-vhdl` builds by default: the paper's data1 gains
# (lambda = 3, 6, 6; W = 30; phi = 0.1) in the model-free adaptive fuzzy-estimator
# SMC (tau = F - K_D s - W sat(s/phi), F from the three fuzzy estimators), the
# full controller. The same file closes the loop in fixed point:
#   pumactl run configs/fpga.yaml --set controller.arithmetic=fixed
# The SMC-only datapath (the kind of design the paper's VHDL shows):
#   --set 'controller.estimators=[]'
name: fpga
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
  Gamma: 50
  estimators: [F1, F2, F3]
  fuzzy: {sets: 5, membership: triangular}
  rate: 1000
sim: {duration: 10.0}
hdl:
  word_length: 18          # every data signal; 18 bits fit one MULT18X18 per multiply
  gain_word_length: 18
  architecture: parallel   # or shared: one datapath time-multiplexed over the joints
  pipeline: multipliers    # none | multipliers | all
  gains: runtime           # runtime (write port) | constant
