"""hdl_gen.bittrue: the bit-true integer model: numpy, the generated numba code and its cache,
the controller pumactl drives.
"""
