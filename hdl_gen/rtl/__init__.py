"""hdl_gen.rtl: the RTL in MyHDL and its conversion: the operators, the controller, the serial
datapath, the board top.
"""
