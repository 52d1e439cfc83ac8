"""The super-twisting law on the FPGA datapath: its formats and its sample, on ``Ops``.

Per joint, in fixed point, the float law's operations in its order::

    e = q - q_d,  edot = qd - qd_d,  s = edot + lambda e
    sgn = clamp(s * 2**frac(s), -1, 1)       (exactly sgn(s): any s of one LSB or more)
    tau = v - (k1 sqrt(|s|)) sgn,   |s| = s sgn
    v  <- v - (k2 dt) sgn

The square root is the ``sqrt`` family's (:mod:`hdl_gen.design.sqrt`); every other
operation is a core one. The design takes the FPGA top's five inputs (``qdd_d`` is not
read) and the ``hdl`` section's word lengths and ranges: ``q``, ``qd``, ``s`` and
``tau`` as the fuzzy SMC's design reads them (the integrator ``v`` takes tau's range).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS
from hdl_gen.design.fixed import FixedSpec, QFormat, bits_needed, frac_for, gain_register
from hdl_gen.design.law import DatapathLaw
from pumactl.spec import ConfigError

SIGNALS = {
    "q": ("q", "encoder position q and reference q_d, rad"),
    "e": ("q", "e = q - q_d, rad"),
    "qd": ("qd", "encoder velocity, reference qd_d and edot, rad/s"),
    "qdd": ("qdd", "reference acceleration qdd_d (a port the law does not read), rad/s^2"),
    "s": ("s", "s = edot + lambda e, lambda e and |s|, rad/s"),
    "sgn": ("1", "sgn(s), -1, 0 or 1"),
    "root": ("sqrt s", "|s|^(1/2), (rad/s)^(1/2)"),
    "tau": ("tau", "tau, k1 |s|^(1/2), k2 dt sgn(s) and the integrator v, N m"),
}
GAINS = {"lambda": "sliding slope lambda, 1/s",
         "k1": "gain k1 on |s|^(1/2) sgn(s), N m (rad/s)^-1/2",
         "k2_dt": "integral gain k2 dt, N m per period"}
# a gain register holds up to this many times its configured value (a host or the
# lambda supervisor may raise it)
HEADROOM = 2.0


def sample(ops) -> None:
    """One joint's control sample on ``ops``: reads the inputs, writes ``tau`` and ``s``."""
    f = ops.spec.formats
    with ops.block("surface"):
        q, q_d = ops.input("q", f["q"]), ops.input("q_d", f["q"])
        qd, qd_d = ops.input("qd", f["qd"]), ops.input("qd_d", f["qd"])
        e = ops.sub(q, q_d, f["e"], "e")
        edot = ops.sub(qd, qd_d, f["qd"], "edot")
        s = ops.add(edot, ops.mul(ops.gain("lambda"), e, f["s"], "lambda_e"), f["s"], "s")
        ops.output("s", s)
    with ops.block("switching"):
        # s * 2**frac(s) is the code of s: one LSB already saturates sgn to +-1
        sgn = ops.mul(s, ops.const(1, QFormat(2, -f["s"].frac)), f["sgn"], "sgn")
        root = ops.sqrt(ops.mul(s, sgn, f["s"], "abs_s"), f["root"], "root")
        twist = ops.mul(ops.mul(ops.gain("k1"), root, f["tau"], "k1_root"), sgn, f["tau"],
                        "k1_root_sgn")
        v = ops.state("v", f["tau"])
        ops.output("tau", ops.sub(v, twist, f["tau"], "tau"))
    with ops.block("integrator"):
        ops.update("v", ops.sub(v, ops.mul(ops.gain("k2_dt"), sgn, f["tau"], "k2_dt_sgn"),
                                f["tau"], "v"))


def problem(c) -> tuple[str, str] | None:
    """Why a super-twisting spec is not this datapath's law, or None."""
    if c.velocity != "measured":
        return ("controller.velocity", "the super-twisting datapath takes the measured "
                "velocity (its difference is not in the datapath)")
    return None


def design(c, hdl, source: str = "<scenario>") -> FixedSpec:
    """The datapath's formats for a super-twisting spec and an ``hdl`` section.

    Raises
    ------
    ConfigError
        A word too short for a signal's range, or a gain above its register.
    """
    r = hdl.ranges
    bounds = {"q": r.q, "qd": r.qd, "qdd": r.qdd, "s": r.s, "sqrt s": math.sqrt(r.s),
              "tau": r.tau}
    formats = {}
    for name, (key, note) in SIGNALS.items():
        width = int(hdl.widths.get(name, hdl.word_length))
        if key == "1":  # sgn: -1, 0 or 1, one fraction bit so that |s| = s sgn is exact
            formats[name] = QFormat(3, 1, lo=-2, hi=2)
            continue
        frac = frac_for(bounds[key], width)
        if frac < hdl.min_fraction_bits:
            raise ConfigError(source, "hdl.word_length",
                              f"{width} bits is too small for signal '{name}' ({note}, "
                              f"|x| <= {bounds[key]:g}): it needs "
                              f"{bits_needed(bounds[key], hdl.min_fraction_bits)} bits")
        formats[name] = QFormat(width, frac)
    unknown = sorted(set(hdl.widths) - set(SIGNALS))
    if unknown:
        raise ConfigError(source, "hdl.widths", f"unknown signal(s) {', '.join(unknown)}; "
                          f"known: {', '.join(SIGNALS)}")
    values = {"lambda": np.array(c.lambda_), "k1": np.array(c.k1),
              "k2_dt": np.array(c.k2) / c.rate}
    tops = {"lambda": float(np.max(c.tuning.lambda_max if c.tuning.enabled else c.lambda_)),
            "k1": float(np.max(c.k1)) * HEADROOM, "k2_dt": float(np.max(c.k2)) / c.rate * HEADROOM}
    gain_formats, gains, gain_values = {}, {}, {}
    for name in GAINS:  # lambda's register is the hdl section's; k1's and k2 dt's, HEADROOM
        bound = hdl.gain_ranges.lambda_ if name == "lambda" else tops[name]
        gain_formats[name], gains[name], gain_values[name] = gain_register(
            name, GAINS[name], values[name], tops[name], bound, "hdl.gain_ranges.lambda", hdl,
            source)
    return FixedSpec(formats=formats, gain_formats=gain_formats, gains=gains,
                     gain_values=gain_values, consts={}, partitions={}, estimators=(),
                     velocity=c.velocity, rate=c.rate, rules=0, hdl=hdl, law=law())


@functools.cache
def law() -> DatapathLaw:
    """The super-twisting datapath law (the controller type's ``hardware``)."""
    return DatapathLaw("super_twisting", INPUTS, INPUT_FORMATS, SIGNALS, GAINS, ("sqrt",),
                       problem, design, sample, clamps=("sgn",))
