"""The fixed-point specification: one format for every signal of the controller datapath.

Every signal is a signed two's-complement integer ``x`` that stands for the real
value ``x * 2**-frac``. Its saturation bounds are symmetric, ``|x| <= 2**(width-1) - 1``
(so that a product of two values never reaches ``2**(wa+wb-2)`` and fits
``wa + wb - 1`` bits), unless a signal names tighter ones (the fuzzy-set
coordinate ``u`` lives in ``[0, n - 1]``).

Formats are derived from the configured ranges (``hdl.ranges`` and
``hdl.gain_ranges``) and word lengths: a signal with bound R in W bits gets the
largest ``frac`` with ``R * 2**frac <= 2**(W-1) - 1``. A format with fewer than
``hdl.min_fraction_bits`` fraction bits is rejected, with the bits it needs.

This module is the single source of truth: the integer model
(:mod:`hdl_gen.bittrue.model`), the RTL widths (:mod:`hdl_gen.rtl.ops`), the test vectors
and the reports all read :class:`FixedSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hdl_gen.design.spec import HdlSpec
from pumactl.spec import ConfigError, Scenario, registry

INT64_BITS = 63  # every intermediate of the integer model must fit a signed int64


@dataclass(frozen=True)
class QFormat:
    """A signed fixed-point format: ``width`` bits, ``frac`` of them fraction bits.

    ``lo`` and ``hi`` are the saturation bounds as integers (default: the
    symmetric full range). ``frac`` may be negative (a bound above the word's reach).
    """

    width: int
    frac: int
    lo: int | None = None
    hi: int | None = None

    @property
    def max_int(self) -> int:
        return (1 << (self.width - 1)) - 1

    @property
    def lo_int(self) -> int:
        return -self.max_int if self.lo is None else self.lo

    @property
    def hi_int(self) -> int:
        return self.max_int if self.hi is None else self.hi

    @property
    def lsb(self) -> float:
        """The value of one LSB."""
        return 2.0 ** -self.frac

    @property
    def max_value(self) -> float:
        return self.hi_int * self.lsb

    def quantize(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Round real values to this format (half up) and saturate.

        Returns the int64 codes and a boolean mask of the saturated elements.
        """
        scaled = np.floor(np.asarray(x, dtype=float) * 2.0**self.frac + 0.5)
        scaled = np.nan_to_num(scaled, nan=0.0)
        clipped = np.clip(scaled, self.lo_int, self.hi_int)
        return clipped.astype(np.int64), clipped != scaled

    def to_float(self, codes) -> np.ndarray:
        return np.asarray(codes, dtype=float) * self.lsb

    def describe(self) -> str:
        return f"s{self.width}.{self.frac}"

    def as_dict(self) -> dict:
        return {"width": self.width, "frac": self.frac, "lo": self.lo_int, "hi": self.hi_int,
                "lsb": self.lsb, "max": self.max_value}


def frac_for(bound: float, width: int) -> int:
    """The largest fraction bit count with ``bound * 2**frac <= 2**(width-1) - 1``."""
    return math.floor(math.log2(((1 << (width - 1)) - 1) / bound))


def bits_needed(bound: float, frac: int) -> int:
    """The word length that holds ``bound`` with ``frac`` fraction bits (sign included)."""
    return math.ceil(math.log2(bound * 2.0**frac + 1)) + 1


# Every data signal: its range key in hdl.ranges (or how its bound is derived), and a note.
# Names are the ones the datapath (hdl_gen.design.datapath) uses.
DATA_SIGNALS: dict[str, tuple[str, str]] = {
    "q": ("q", "encoder position q and reference q_d, rad"),
    "e": ("q", "e = q - q_d, rad"),
    "qd": ("qd", "encoder velocity, reference qd_d, and edot, rad/s"),
    "dq": ("qd/rate", "q_k - q_(k-1) (difference velocity), rad"),
    "s": ("s", "s = edot + lambda e, and lambda e, rad/s"),
    "sat": ("1", "sat(s / phi), in [-1, 1]"),
    "tau": ("tau", "tau, F, F_e, K_D s, W sat, theta eps, N m"),
    "qdd": ("qdd", "qdd_d, qdd_r, lambda edot, the qdd estimate, rad/s^2"),
    "dqd": ("qdd_raw/rate", "qd_k - qd_(k-1), rad/s"),
    "qdd_raw": ("qdd_raw", "(qd_k - qd_(k-1)) * rate and the filter error, rad/s^2"),
    "w": ("1", "memberships 1 - t, t and rule weights, in [0, 1]"),
    "theta": ("theta_max", "a consequent theta, N m"),
    "adapt": ("adapt", "Gamma dt s and Gamma dt s eps, N m"),
}

GAINS: dict[str, str] = {
    "lambda": "sliding slope lambda, 1/s",
    "KD": "linear gain K_D, N m s/rad",
    "W": "switching gain W, N m",
    "inv_phi": "1 / phi, s/rad",
    "gamma_dt": "adaptation gain Gamma / rate, N m per rad/s",
}
GAIN_RANGE_KEYS = {"lambda": "lambda_", "KD": "KD", "W": "W", "inv_phi": "inv_phi",
                   "gamma_dt": "gamma_dt"}


@dataclass(frozen=True)
class Partition:
    """A triangular fuzzy partition in fixed point: ``n`` sets over ``[low, high]``.

    ``low`` is in the input's format; ``inv_spacing`` = (n-1)/(high-low) is a
    constant in ``inv_fmt``; ``u = (clip(x) - low) * inv_spacing`` is in ``u_fmt``
    with bounds [0, n-1]. ``span_fmt`` holds ``clip(x) - low`` in [0, high-low].
    """

    input: str
    n: int
    low: int
    span: int
    span_fmt: QFormat
    inv_spacing: int
    inv_fmt: QFormat
    u_fmt: QFormat


@dataclass(frozen=True)
class FixedSpec:
    """Formats, gains, constants and structure of one controller datapath.

    Attributes
    ----------
    formats : name -> QFormat, every data signal (see ``DATA_SIGNALS``)
    gain_formats : name -> QFormat, every gain register (see ``GAINS``)
    gains : name -> (n,) int codes of the configured gains (per joint; n = :attr:`joints`)
    gain_values : name -> (n,) the real gains those codes stand for
    consts : name -> (int code, QFormat) of the datapath constants
    partitions : input name -> Partition (``q`` and each estimator's second input)
    estimators : the estimators present, a subset of ("F1", "F2", "F3")
    velocity : "measured" or "difference"
    rate : controller rate, Hz
    rules : rules per estimator and joint (n_q x n_x)
    hdl : the HdlSpec it came from
    law : the :class:`~hdl_gen.design.law.DatapathLaw` it is a design of
    """

    formats: dict[str, QFormat]
    gain_formats: dict[str, QFormat]
    gains: dict[str, np.ndarray]
    gain_values: dict[str, np.ndarray]
    consts: dict[str, tuple[int, QFormat]]
    partitions: dict[str, Partition]
    estimators: tuple[str, ...]
    velocity: str
    rate: float
    rules: int
    hdl: object
    law: object = None  # the DatapathLaw (hdl_gen.design.law) the formats are for

    @property
    def joints(self) -> int:
        """Joints the datapath serves: the length of its per-joint gains, which the
        scenario gives one per joint of its plant."""
        return len(next(iter(self.gains.values())))

    def describe(self) -> dict:
        """A plain summary for manifests and reports."""
        return {
            "signals": {k: {**f.as_dict(), "note": self.law.signals[k][1]}
                        for k, f in self.formats.items()},
            "gains": {k: {**self.gain_formats[k].as_dict(), "note": self.law.gains[k],
                          "codes": self.gains[k].tolist(),
                          "values": self.gain_values[k].tolist()} for k in self.law.gains},
            "constants": {k: {"code": c, **f.as_dict(), "value": c * f.lsb}
                          for k, (c, f) in self.consts.items()},
            "partitions": {k: {"sets": p.n, "low_code": p.low, "inv_spacing_code": p.inv_spacing,
                               "u": p.u_fmt.as_dict()} for k, p in self.partitions.items()},
            "estimators": list(self.estimators), "rules_per_estimator_and_joint": self.rules,
            "velocity": self.velocity, "rate_hz": self.rate,
        }


def gain_register(name: str, note: str, value, top: float, bound: float, bound_key: str,
                  hdl: HdlSpec, source: str) -> tuple[QFormat, np.ndarray, np.ndarray]:
    """A gain register's format (``hdl.gain_word_length`` bits holding ``bound``), the
    codes of ``value`` (per joint) and the gains those codes stand for; every law's
    design takes its gains so.

    Raises
    ------
    ConfigError
        ``top`` (the largest value the register must take) above ``bound`` (the key
        ``bound_key`` sets it), or a word too short for ``hdl.min_fraction_bits``.
    """
    if top > bound:
        raise ConfigError(source, bound_key, f"{note} reaches {top:g}, above the register's "
                          f"bound {bound:g}")
    width = hdl.gain_word_length
    frac = frac_for(bound, width)
    if frac < hdl.min_fraction_bits:
        raise ConfigError(source, "hdl.gain_word_length",
                          f"{width} bits is too small for gain '{name}' (|x| <= {bound:g}): "
                          f"it needs {bits_needed(bound, hdl.min_fraction_bits)} bits")
    fmt = QFormat(width, frac)
    codes, _ = fmt.quantize(value)
    return fmt, codes, fmt.to_float(codes)


def _const(value: float, width: int) -> tuple[int, QFormat]:
    fmt = QFormat(width, frac_for(abs(value), width) if value else width - 2)
    code, _ = fmt.quantize(value)
    return int(code), fmt


def from_scenario(scenario: Scenario, source: str = "<scenario>") -> FixedSpec:
    """The datapath's formats for a scenario's controller and ``hdl`` section, for as many
    joints as its plant has (the controller's per-joint gains carry that count: the
    scenario checks them against the plant). The datapath's laws are model-free, so no
    constant of the arm enters it; any arm, the paper's or one of ``plant.arm``, is
    served."""
    return from_controller(scenario.controller, scenario.hdl, source)


def fold_extreme(extremes: dict, key: str, fmt, top: float) -> None:
    """Keep the largest |value| seen for ``key`` (``hdl-ranges``): ``extremes[key]`` is
    (its format, the largest so far). The numpy model and the compiled loop fold theirs
    here."""
    old = extremes.get(key)
    extremes[key] = (fmt, top if old is None else max(old[1], top))


# What a controller type without a hardware law is told (the one datapath there is)
NO_DATAPATH = ("the FPGA design is the model-free fuzzy SMC (it has no model M^ C^ G^): use "
               "type: fuzzy_smc with model_free: true (estimators: [] for the SMC-only "
               "datapath)")


def hardware_law(c):
    """The :class:`~hdl_gen.design.law.DatapathLaw` of controller spec ``c``'s type (the
    registry's), or None."""
    return registry.hardware_law(c.type)


def law_problem(c) -> tuple[str, str] | None:
    """Why the controller spec ``c`` is not a law the FPGA design implements: (the
    offending key, the problem), or None when it is. Its type's hardware law decides
    (:func:`fuzzy_smc_problem` for the fuzzy SMC); a type without one is refused. The
    one test of it, for ``validate``, the scenario check and the export."""
    law = hardware_law(c)
    if law is None:
        return ("controller.type", NO_DATAPATH)
    return law.problem(c)


def fuzzy_smc_problem(c) -> tuple[str, str] | None:
    """Why a fuzzy SMC spec is not the datapath's law (model-free, triangular sets, no
    sigma-modification), or None."""
    if not c.model_free:
        return ("controller.type", NO_DATAPATH)
    if c.fuzzy.membership != "triangular":
        return ("controller.fuzzy.membership",
                "the FPGA design needs triangular sets (two active per input)")
    if c.sigma != 0.0:
        return ("controller.sigma", "the FPGA design has no sigma-modification; set sigma: 0")
    return None


def universe_floors(controller) -> dict[str, float]:
    """Bounds a range may not go under: the fuzzy universes its signal is partitioned on."""
    fz = controller.fuzzy
    floors = {"q": max(abs(x) for x in fz.q_range)}
    est = controller.estimators
    if "F1" in est:
        floors["qd"] = max(abs(x) for x in fz.qd_range)
    qdd = [max(abs(x) for x in r) for name, r in (("F2", fz.qddr_range), ("F3", fz.qdd_range))
           if name in est]
    if qdd:
        floors["qdd"] = max(qdd)
    return floors


def from_controller(c, hdl: HdlSpec, source: str = "<scenario>") -> FixedSpec:
    """Derive the datapath's formats from a controller spec and an ``hdl`` section, by
    its type's hardware law.

    Raises
    ------
    ConfigError
        If the controller is not a law of the FPGA design (:func:`law_problem`), a word
        length is too small for its configured range, or a gain does not fit its
        register.
    """
    problem = law_problem(c)
    if problem is not None:
        raise ConfigError(source, *problem)
    return hardware_law(c).design(c, hdl, source)


def fuzzy_smc_design(c, hdl: HdlSpec, source: str = "<scenario>") -> FixedSpec:
    """The fuzzy SMC datapath's formats for a spec that is its law (see
    :func:`from_controller`)."""
    if hdl.inputs == "held":
        why = ("architecture is " + hdl.architecture if hdl.architecture != "parallel"
               else "the estimators keep rules" if c.estimators
               else "velocity: difference keeps the last position" if c.velocity != "measured"
               else "")
        if why:
            raise ConfigError(source, "hdl.inputs",
                              f"held inputs need the parallel architecture and a datapath "
                              f"without state (estimators: [], velocity: measured); here the "
                              f"{why}")
    r = hdl.ranges
    bounds = {"q": r.q, "qd": r.qd, "qd/rate": r.qd / c.rate, "s": r.s, "1": 1.0,
              "tau": r.tau, "qdd": r.qdd, "qdd_raw/rate": r.qdd_raw / c.rate,
              "qdd_raw": r.qdd_raw, "theta_max": c.theta_max, "adapt": r.adapt}
    used = {"q", "e", "qd", "s", "sat", "tau", "qdd"}  # qdd: the qdd_d input port
    used |= {"dq"} if c.velocity == "difference" else set()
    used |= {"w", "theta", "adapt"} if c.estimators else set()
    used |= {"dqd", "qdd_raw"} if "F3" in c.estimators else set()
    formats: dict[str, QFormat] = {}
    too_small = []
    for name, (key, note) in DATA_SIGNALS.items():
        width = int(hdl.widths.get(name, hdl.word_length))
        bound = bounds[key]
        frac = frac_for(bound, width)
        if frac < hdl.min_fraction_bits and name in used:
            too_small.append((name, note, width, bound,
                              bits_needed(bound, hdl.min_fraction_bits)))
        if key == "1":  # sat(s/phi) and memberships: clamp at exactly 1, not the word's reach
            one = 1 << frac
            formats[name] = QFormat(width, frac, lo=0 if name == "w" else -one, hi=one)
        else:
            formats[name] = QFormat(width, frac)
    if too_small:
        name, note, width, bound, need = too_small[0]
        others = "".join(f"; {n} needs {b}" for n, _, _, _, b in too_small[1:])
        raise ConfigError(source, f"hdl.widths.{name}" if name in hdl.widths
                          else "hdl.word_length",
                          f"{width} bits is too small for signal '{name}' ({note}, "
                          f"|x| <= {bound:g}): it needs {need} bits for "
                          f"{hdl.min_fraction_bits} fraction bits{others}")
    unknown = sorted(set(hdl.widths) - set(DATA_SIGNALS))
    if unknown:
        raise ConfigError(source, "hdl.widths", f"unknown signal(s) {', '.join(unknown)}; "
                          f"known: {', '.join(DATA_SIGNALS)}")

    values = {"lambda": np.array(c.lambda_), "KD": np.array(c.KD), "W": np.array(c.W),
              "inv_phi": 1.0 / np.array(c.phi),
              # adapt: false freezes theta at 0, as in the float controller
              "gamma_dt": np.array(c.Gamma) / c.rate * (1.0 if c.adapt else 0.0)}
    if c.tuning.enabled:  # the supervisor writes lambda up to its clamp
        values_max = {"lambda": np.array(c.tuning.lambda_max)}
    else:
        values_max = {}
    gain_formats, gains, gain_values = {}, {}, {}
    for name in GAINS:
        key = "lambda" if name == "lambda" else GAIN_RANGE_KEYS[name]
        gain_formats[name], gains[name], gain_values[name] = gain_register(
            name, GAINS[name], values[name], float(np.max(values_max.get(name, values[name]))),
            getattr(hdl.gain_ranges, GAIN_RANGE_KEYS[name]), f"hdl.gain_ranges.{key}", hdl,
            source)

    consts = {"rate": _const(c.rate, hdl.gain_word_length),
              "accel_gain": _const(1.0 - math.exp(-2 * math.pi * c.accel_cutoff / c.rate),
                                   hdl.gain_word_length)}
    fz = c.fuzzy
    nq, nx = fz.q_sets or fz.sets, fz.x_sets or fz.sets
    universes = {"q": (fz.q_range, nq, "q"), "F1": (fz.qd_range, nx, "qd"),
                 "F2": (fz.qddr_range, nx, "qdd"), "F3": (fz.qdd_range, nx, "qdd")}
    partitions = {}
    for name, ((low, high), n, fmt_key) in universes.items():
        if name != "q" and name not in c.estimators:
            continue
        xf = formats[fmt_key]
        if max(abs(low), abs(high)) > xf.max_value:
            raise ConfigError(source, f"hdl.ranges.{fmt_key}",
                              f"the universe [{low:g}, {high:g}] of {name}'s input does not fit "
                              f"the signal's range {xf.max_value:g}")
        low_code = int(xf.quantize(low)[0])
        span_code = int(xf.quantize(high)[0]) - low_code
        # d = clip(x) - low spans twice the input's bound: drop fraction bits until it
        # fits the word length, so that u = d * (n-1)/span stays one MULT18X18 at 18 bits
        span_frac = xf.frac
        while span_frac > 0 and bits_needed(span_code * xf.lsb, span_frac) > hdl.word_length:
            span_frac -= 1
        drop = xf.frac - span_frac
        span_hi = (span_code + (1 << drop >> 1)) >> drop
        span_fmt = QFormat(bits_needed(span_code * xf.lsb, span_frac), span_frac, lo=0,
                           hi=span_hi)
        inv_code, inv_fmt = _const((n - 1) / (span_code * xf.lsb), hdl.gain_word_length)
        ufrac = formats["w"].frac  # t = u - floor(u) becomes a membership: same format as w
        u_fmt = QFormat(bits_needed(n - 1, ufrac), ufrac, lo=0, hi=(n - 1) << ufrac)
        partitions[name] = Partition(fmt_key, n, low_code, span_code, span_fmt, inv_code,
                                     inv_fmt, u_fmt)
    spec = FixedSpec(formats=formats, gain_formats=gain_formats, gains=gains,
                     gain_values=gain_values, consts=consts, partitions=partitions,
                     estimators=tuple(c.estimators), velocity=c.velocity, rate=c.rate,
                     rules=nq * nx, hdl=hdl, law=hardware_law(c))
    return spec
