"""hdl_gen.design: the backend-free design: formats, the law, the op graph and schedule, the
register map, the hdl section.
"""
