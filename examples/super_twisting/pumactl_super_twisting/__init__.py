"""Levant's super-twisting sliding-mode controller, a pumactl plugin.

Installed (``pip install examples/super_twisting``), it adds the controller type
``super_twisting`` to every pumactl command: ``run``, ``sweep``, ``tune``, ``validate``
and the compiled kernel. Uninstalled, pumactl knows nothing of it. docs/extending.md
walks through it.
"""

from pumactl.spec.registry import ControllerType, Plugin
from pumactl_super_twisting.law import SuperTwistingSMC
from pumactl_super_twisting.spec import SuperTwistingSpec


def hardware():
    """The law's FPGA datapath, loaded when needed (it imports the FPGA plugin)."""
    from pumactl_super_twisting.hardware import law

    return law()


def build(specs, gains, base) -> SuperTwistingSMC:
    """The controller of a batch of specs (``gains`` stacks a field to (N, n))."""
    return SuperTwistingSMC(**gains("lambda_", "k1", "k2"), **base)


PLUGIN = Plugin("super_twisting", controllers=(
    ControllerType(SuperTwistingSpec, build, tuned=True, kernel=SuperTwistingSMC.LANES,
                   hardware=hardware),
))

__all__ = ["PLUGIN", "SuperTwistingSMC", "SuperTwistingSpec"]
