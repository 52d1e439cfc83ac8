"""hdl_gen.catalog: parts, boards and place-and-route targets, as data."""
