"""The plants: the PUMA 560's explicit AKB model (joints 1 to 3), and any serial arm
from a URDF or a DH table (:mod:`pumactl.plant.chain`), with the shipped arms."""

from pathlib import Path

from pumactl.plant.chain import Chain
from pumactl.plant.dh import from_dh
from pumactl.plant.params import PARAMETER_NAMES, Puma560Params, corner, scaled, uniform_in_box
from pumactl.plant.puma560 import Puma560
from pumactl.plant.urdf import from_urdf

ARMS = ("puma560_6dof", "ur5")  # shipped DH tables, in pumactl/plant/arms/


def arm_path(name: str) -> Path:
    """The file of a shipped arm (``puma560_6dof``, ``ur5``): a DH table in YAML."""
    if name not in ARMS:
        raise KeyError(f"no shipped arm {name!r}; one of {', '.join(ARMS)}")
    return Path(__file__).parent / "arms" / f"{name}.yaml"


__all__ = ["ARMS", "PARAMETER_NAMES", "Chain", "Puma560", "Puma560Params", "arm_path",
           "corner", "from_dh", "from_urdf", "scaled", "uniform_in_box"]
