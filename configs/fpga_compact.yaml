# The full controller of configs/fpga.yaml (the three fuzzy estimators, adaptation, the
# runtime gain port that lambda tuning writes) made to fit 3,000 LUTs of the paper's
# XA3S1600E: 16 multipliers instead of 8, 16-bit data and 14-bit gains instead of 18,
# and narrowings that truncate. What it costs in the closed loop (pumactl run ... --set
# controller.arithmetic=fixed, against float): docs/fpga.md.
#   pumactl export-vhdl configs/fpga_compact.yaml
name: fpga_compact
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
  word_length: 16          # every data signal (18 in configs/fpga.yaml)
  gain_word_length: 14     # every gain register (18 there)
  rounding: floor          # a narrowing truncates: no rounding adder (half_up there)
  architecture: serial     # the op graph list-scheduled onto `multipliers` MULT18X18s;
  multipliers: 16          # fewer operand multiplexers (8 there; 24 schedules onto 16)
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
