# The super-twisting SMC on the FPGA: pumactl export-vhdl <this file> builds, checks,
# proves and routes its datapath (pumactl_super_twisting.hardware), and
#   pumactl run <this file> --set controller.arithmetic=fixed
# closes the loop with it bit-true.
name: super_twisting_fpga
controller:
  type: super_twisting
  rate: 1000.0
  lambda: [5.0, 8.0, 8.0]
  k1: [60.0, 100.0, 40.0]
  k2: [1000.0, 2000.0, 800.0]
  arithmetic: float
sim:
  duration: 2.0
hdl:
  word_length: 18
  gain_word_length: 18
  architecture: serial     # the op graph list-scheduled onto `multipliers` MULT18X18s,
  multipliers: 4           # one joint after the other (parallel: a datapath per joint)
