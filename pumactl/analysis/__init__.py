"""The analysis layer: metrics of finished simulations (:mod:`pumactl.analysis.metrics`)."""
