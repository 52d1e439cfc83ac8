# The 6-DOF PUMA 560's controller on the chip: the model-free adaptive fuzzy-estimator
# SMC of configs/fpga.yaml (tau = F - K_D s - W sat(s/phi), F from the three fuzzy
# estimators), one joint after the other through the serial datapath, for all six
# joints of the full arm (pumactl arm puma560_6dof, Corke and Armstrong-Helouvry's
# parameters). The gains are configs/arms/puma560_6dof_fuzzy.yaml's: the wrist's a
# tenth of the arm's, its links and rotors being that much lighter. The same file
# closes the loop in fixed point:
#   pumactl run configs/fpga_6dof.yaml --set controller.arithmetic=fixed
name: fpga_6dof
seed: 0
plant:
  arm: puma560_6dof
trajectory:
  type: quintic            # from rest to rest through a via point, stopping there
  start: [0, 0, 0, 0, 0, 0]
  via: [[0.4, 0.5, -0.2, -0.3, 0.3, 0.4]]
  via_times: [1.0]
  final: [0.8, 0.6, -0.8, 0.5, 0.6, 0.8]
  duration: 2.5
controller:
  type: fuzzy_smc
  model_free: true
  arithmetic: float
  lambda: [8, 8, 8, 10, 10, 10]
  KD: [40, 40, 20, 4, 4, 4]
  W: [20, 20, 10, 2, 2, 2]
  phi: 0.2
  Gamma: [50, 50, 50, 5, 5, 5]
  estimators: [F1, F2, F3]
  fuzzy: {sets: 5, membership: triangular}
  rate: 1000
sim: {duration: 4.0}
hdl:
  word_length: 18
  gain_word_length: 18
  architecture: serial     # six passes of one joint's op graph on 8 MULT18X18s
  multipliers: 8
  gains: runtime
  device: xa3s1600e        # the paper's chip: the report checks the design fits it
  # Proposed by `pumactl hdl-ranges configs/fpga_6dof.yaml --sweep
  # configs/sweeps/hdl_ranges_6dof.yaml` (1.25 x the largest magnitude over 256
  # closed-loop runs: 40 % torque noise on every joint, the arm's link parameters in a
  # +-20 % box, random initial positions). q and qd are the fuzzy universes' floors
  # (+-3.2 rad, +-4 rad/s), the ranges the signals must hold whatever the sweep saw.
  ranges: {q: 3.2, qd: 4.0, s: 2.14, tau: 141.0, qdd: 78.3, qdd_raw: 134.0, adapt: 0.107}
