"""hdl_gen.app: the CLI commands and their plugin glue."""
