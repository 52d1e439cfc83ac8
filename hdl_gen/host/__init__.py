"""hdl_gen.host: the host side of the board's bridge (pumactl hil)."""
