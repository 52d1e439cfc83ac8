"""The PUMA 560 plant: constants with tolerances, and the explicit AKB model."""

from pumactl.plant.params import PARAMETER_NAMES, Puma560Params, corner, scaled, uniform_in_box
from pumactl.plant.puma560 import Puma560

__all__ = ["PARAMETER_NAMES", "Puma560", "Puma560Params", "corner", "scaled", "uniform_in_box"]
