"""hdl_gen.toolchain: finding and running the external tools, and reading their reports."""
