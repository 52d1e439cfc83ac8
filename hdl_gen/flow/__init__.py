"""hdl_gen.flow: the flows that write export folders: export, report, bitstream, explore,
ranges, doctor.
"""
