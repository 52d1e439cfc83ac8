"""The ``hdl`` section of a scenario: fixed-point formats and architecture of the export.

The core does not know this section: :mod:`hdl_gen.plugin` registers it with
:mod:`pumactl.spec.registry`, and the scenario loader validates it like any
other section (unknown keys, types, checks, one-line errors).
"""

from __future__ import annotations

from typing import Any, Literal

from pumactl.spec import FieldError
from pumactl.spec.schema import Schema, at_least, nonnegative, option, positive, schema, section


@schema
class HdlRanges(Schema):
    """Bounds of the datapath's signals (symmetric, |x| <= bound); formats derive from them."""

    q: float = option(4.0, check=positive, doc="q, q_d and e = q - q_d, rad")
    qd: float = option(8.0, check=positive, doc="qd, qd_d and edot, rad/s")
    s: float = option(16.0, check=positive, doc="s and lambda e, rad/s")
    tau: float = option(256.0, check=positive, doc="tau, F, K_D s, W sat and theta eps, N m")
    qdd: float = option(64.0, check=positive, doc="qdd_d, qdd_r, lambda edot, the qdd "
                        "estimate, rad/s^2")
    qdd_raw: float = option(1024.0, check=positive,
                            doc="the backward difference of qd (F3's filter input), rad/s^2")
    adapt: float = option(1.0, check=positive,
                          doc="Gamma dt s and Gamma dt s eps (one adaptation step), N m")


@schema
class HdlGainRanges(Schema):
    """Bounds of the runtime gain registers (what the write port can set)."""

    lambda_: float = option(64.0, check=positive, doc="lambda, 1/s")
    KD: float = option(256.0, check=positive, doc="K_D, N m s/rad")
    W: float = option(256.0, check=positive, doc="W, N m")
    inv_phi: float = option(64.0, check=positive, doc="1 / phi, s/rad")
    gamma_dt: float = option(1.0, check=positive, doc="Gamma / rate, N m per rad/s")


def _device(value: Any) -> str | None:
    from hdl_gen.catalog.devices import DEVICES

    return None if value in DEVICES else (f"unknown device {value!r}; known: "
                                          f"{', '.join(sorted(DEVICES))}")


def _widths(value: Any) -> str | None:
    bad = {k: v for k, v in value.items() if v != int(v) or not 2 <= v <= 31}
    return f"word lengths must be whole numbers from 2 to 31, got {bad}" if bad else None


def _route_target(name: str) -> str | None:
    from hdl_gen.catalog.targets import TARGETS

    return None if name in TARGETS else f"unknown target {name!r}; known: {', '.join(TARGETS)}"


@schema
class RouteSpec(Schema):
    """Place and route on a real device (``hdl_gen/toolchain/route.py``): the report's measured
    figures."""

    target: str = option("lfe5u-85f", check=_route_target,
                         doc="device placed and routed by the open toolchain "
                         "(hdl_gen/toolchain/route.py)")
    clock_mhz: float = option(50.0, check=positive, doc="the clock constraint, MHz")
    seeds: int = option(5, check=at_least(1), doc="placer seeds, 1..seeds: min, median, max")


@schema
class HdlSpec(Schema):
    """Fixed-point formats and architecture of the exported controller (``hdl_gen``)."""

    word_length: int = option(18, check=at_least(4),
                              doc="bits of every data signal (18 fits one MULT18X18)")
    gain_word_length: int = option(18, check=at_least(4), doc="bits of every gain register")
    widths: dict[str, float] = option({}, check=_widths,
                                      doc="per-signal word lengths that override word_length, "
                                      "e.g. {theta: 24}")
    min_fraction_bits: int = option(4, check=nonnegative,
                                    doc="a format with fewer fraction bits is rejected")
    architecture: Literal["parallel", "shared", "serial"] = option(
        "parallel", doc="one datapath per joint; one shared by the joints in turn; or "
        "(serial) the op graph list-scheduled onto hdl.multipliers multipliers, one joint "
        "after the other (the default export, configs/fpga.yaml, is serial)")
    multipliers: int = option(8, check=at_least(1),
                              doc="hardware multipliers of the serial architecture")
    device: str = option("xa3s1600e", check=_device,
                         doc="target FPGA (hdl_gen/catalog/devices.py): the report checks the "
                         "design against its budgets")
    pipeline: Literal["none", "multipliers", "operands", "all", "deep"] = option(
        "multipliers", doc="registers after no operator, after every multiplier, also on "
        "every multiplier operand that logic computes (operands: the MULT18X18SIO's A, B "
        "and P registers), after every operator, or (deep) also on every raw product")
    gains: Literal["runtime", "constant"] = option(
        "runtime", doc="gain registers behind a write port, or constants baked in")
    inputs: Literal["registered", "held"] = option(
        "registered", doc="input registers loaded by start, or none (held): the host holds "
        "the inputs from start until valid (parallel architecture, a datapath without "
        "state: no estimators, measured velocity)")
    rounding: Literal["half_up", "floor"] = option(
        "half_up", doc="how every narrowing drops fraction bits: round half up (an adder "
        "per narrowing), or floor (a plain truncation, no logic)")
    ranges: HdlRanges = section(HdlRanges)
    gain_ranges: HdlGainRanges = section(HdlGainRanges)
    route: RouteSpec = section(RouteSpec)

    def __post_init__(self) -> None:
        for key, bits in (("word_length", self.word_length),
                          ("gain_word_length", self.gain_word_length)):
            if bits > 31:
                raise FieldError(key, f"{bits} bits; at most 31 (products must fit int64)")
