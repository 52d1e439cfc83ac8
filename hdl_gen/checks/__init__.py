"""hdl_gen.checks: the checks: vectors, MyHDL, GHDL, Icarus, the gate-level run, the proofs and
the cosimulations.
"""
