"""pumactl: PUMA 560 sliding-mode control, from simulation to FPGA."""

__version__ = "0.1.0"
