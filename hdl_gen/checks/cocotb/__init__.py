"""hdl_gen.checks.cocotb: the cocotb modules that run inside the simulator (not pytest files)."""
