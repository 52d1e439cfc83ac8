# The FPGA design `pumactl export-vhdl` builds by default: the paper's data1 gains
# (lambda = 3, 6, 6; W = 30; phi = 0.1) in the model-free adaptive fuzzy-estimator
# SMC (tau = F - K_D s - W sat(s/phi), F from the three fuzzy estimators), the
# full controller. The same file closes the loop in fixed point:
#   pumactl run configs/fpga.yaml --set controller.arithmetic=fixed
# The SMC-only datapath (the kind of design the paper's VHDL shows):
#   --set 'controller.estimators=[]'; built to the paper's five figures: fpga_smc.yaml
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
  architecture: serial     # the op graph list-scheduled onto `multipliers` MULT18X18s;
  multipliers: 8           # parallel (one datapath per joint) or shared (one for the three)
  pipeline: multipliers    # parallel / shared only: none | multipliers | all | deep
  gains: runtime           # runtime (write port) | constant
  device: xa3s1600e        # the paper's chip: the report checks the design fits it
  # Proposed by `pumactl hdl-ranges` (1.25 x the largest magnitude over the 256
  # closed-loop runs of configs/sweeps/hdl_ranges.yaml: 40 % noise, plant
  # constants in their tolerance box, random initial positions), and a fixed point
  # of it (run again with these, it proposes these); the sweep's runs had no clamp
  # in the datapath with these ranges other than sat(s/phi) and the inputs'
  # clipping to the fuzzy universes, which clamp by design.
  ranges: {q: 3.2, qd: 7.08, s: 8.25, tau: 285.0, qdd: 191.0, qdd_raw: 289.0, adapt: 0.413}
