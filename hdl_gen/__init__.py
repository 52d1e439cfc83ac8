"""hdl_gen: the FPGA controller, from a fixed-point spec to MyHDL, VHDL, Verilog and reports."""
