"""The ``super_twisting`` controller's YAML keys."""

from __future__ import annotations

from typing import Literal

from pumactl.spec import SurfaceBase
from pumactl.spec.scenario import arithmetic_option
from pumactl.spec.schema import PER_RUN, Joint3, option, positive, schema


@schema
class SuperTwistingSpec(SurfaceBase):
    """Super-twisting SMC (Levant): u = -k1 |s|^(1/2) sgn(s) + v, v' = -k2 sgn(s), model-free.

    ``SurfaceBase`` brings ``rate``, ``velocity``, ``model``, ``lambda`` and ``tuning``.
    """

    type: Literal["super_twisting"] = "super_twisting"
    k1: Joint3 = option((60.0, 100.0, 40.0), check=positive,
                        doc="gain on |s|^(1/2) sgn(s), N m (rad/s)^-1/2", batch=PER_RUN)
    k2: Joint3 = option((1000.0, 2000.0, 800.0), check=positive,
                        doc="integral gain on sgn(s), N m/s", batch=PER_RUN)
    arithmetic: str = arithmetic_option(
        "float, or fixed: the bit-true FPGA datapath (pumactl_super_twisting.hardware; the "
        "formats of the scenario's hdl section)")
