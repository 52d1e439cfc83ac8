"""The controller datapath, written once, for every backend.

:func:`joint_datapath` describes one joint's sample of the model-free fuzzy SMC
as a sequence of fixed-point operations on an :class:`Ops` backend::

    e = q - q_d,  edot = v - qd_d   (v: encoder velocity, or (q_k - q_(k-1)) * rate)
    s = edot + lambda e
    sat = clamp(s * (1/phi), -1, 1),  tau = F - (K_D s + W sat)
    F = sum over estimators of sum over the 2 x 2 active rules of theta_r w_r
    theta_r <- sat(theta_r - (Gamma dt s) w_r)      (eq. 95, explicit Euler)

The integer model (:mod:`hdl_gen.bittrue.model`) runs it on numpy int64 arrays; the
RTL generator (:mod:`hdl_gen.rtl.ops`) runs it on MyHDL signals and so builds the
hardware. Both call the same :class:`Ops` primitives, whose arithmetic is fixed
here: products and aligned sums are exact, then every narrowing rounds half
up (``(x + 2**(k-1)) >> k``; with ``hdl.rounding: floor``, ``x >> k``, a plain
truncation with no adder) and saturates to the destination's bounds.
Nothing wraps. The base class also counts operators per block and checks that
every intermediate fits a signed int64 (the proof the issue asks for).
"""

from __future__ import annotations

import functools
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass

from hdl_gen.design.fixed import INT64_BITS, FixedSpec, QFormat

# The law's inputs, per joint, in port order, and the fixed-point format each takes
# (a data signal of hdl_gen.design.fixed.DATA_SIGNALS): the table every backend, the RTL's
# ports, the register map, the vectors and the host read.
INPUTS = ("q", "q_d", "qd", "qd_d", "qdd_d")
INPUT_FORMATS = {"q": "q", "q_d": "q", "qd": "qd", "qd_d": "qd", "qdd_d": "qdd"}

# (i_q offset, i_x offset) of the four active rules of a two-input grid system
CORNERS = ((0, 0), (0, 1), (1, 0), (1, 1))


@dataclass(frozen=True)
class Narrowing:
    """How a result in ``frac_in`` fraction bits becomes ``fmt``: shift right by
    ``shift`` (rounding half up, or with ``floor`` truncating) or left by ``-shift``
    (exact), then clamp to [lo, hi]."""

    shift: int
    lo: int
    hi: int
    floor: bool = False

    def drop(self, x):
        """``x`` (an int or an int64 array) with ``shift`` fraction bits dropped."""
        if self.shift > 0:
            return x >> self.shift if self.floor else (x + (1 << (self.shift - 1))) >> self.shift
        return x << -self.shift if self.shift < 0 else x


class Ops:
    """The core operations and their backend-independent bookkeeping; backends implement
    the ``_``-methods.

    Every public op takes values (backend objects with a ``fmt`` attribute) and
    returns a new value in the requested format. A law that needs more than the core
    uses an operation family, a mixin each backend takes (:class:`FuzzyRuleOps`); the
    law names its families (:attr:`hdl_gen.design.law.DatapathLaw.families`) and a
    backend without one is refused.
    """

    FAMILY = "core"

    def __init__(self, spec: FixedSpec, record: bool = True) -> None:
        self.spec = spec
        self.record = record  # operator counts and width checks (once per design, not per sample)
        self.block_name = "top"
        self.counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.multiplies: list[dict] = []
        self.max_intermediate_bits = 0
        self.floor = spec.hdl.rounding == "floor"

    @contextmanager
    def block(self, name: str):
        """Attribute the ops inside to block ``name`` (for the operator-count report)."""
        outer, self.block_name = self.block_name, name
        try:
            yield
        finally:
            self.block_name = outer

    def _count(self, kind: str, n: int = 1) -> None:
        if self.record:
            self.counts[self.block_name][kind] += n

    def _intermediate(self, bits: int, what: str) -> None:
        if not self.record:
            return
        if bits > INT64_BITS:
            raise ValueError(f"{what}: an intermediate needs {bits} bits, more than the "
                             f"{INT64_BITS} of int64; shorten the word lengths")
        self.max_intermediate_bits = max(self.max_intermediate_bits, bits)

    # --- arithmetic ---------------------------------------------------------------------------
    def mul(self, a, b, fmt: QFormat, label: str):
        frac = a.fmt.frac + b.fmt.frac
        self._intermediate(a.fmt.width + b.fmt.width, label)
        self._count("multipliers")
        if self.record:
            self.multiplies.append({"block": self.block_name, "label": label,
                                    "a_bits": a.fmt.width, "b_bits": b.fmt.width,
                                    "constant": self._is_const(b) or self._is_const(a)})
        return self._mul(a, b, self._narrowing(frac, fmt), fmt, label)

    def add(self, a, b, fmt: QFormat, label: str, subtract: bool = False):
        frac = max(a.fmt.frac, b.fmt.frac)
        sa, sb = frac - a.fmt.frac, frac - b.fmt.frac
        self._intermediate(max(a.fmt.width + sa, b.fmt.width + sb) + 2, label)
        self._count("adders")
        return self._add(a, b, sa, sb, subtract, self._narrowing(frac, fmt), fmt, label)

    def _narrowing(self, frac: int, fmt: QFormat) -> Narrowing:
        return Narrowing(frac - fmt.frac, fmt.lo_int, fmt.hi_int, self.floor)

    def sub(self, a, b, fmt: QFormat, label: str):
        return self.add(a, b, fmt, label, subtract=True)

    def select(self, flag, a, b, label: str):
        """``a`` where the one-bit ``flag`` is set, else ``b`` (same format)."""
        self._count("muxes")
        return self._select(flag, a, b, label)

    # --- sources and state ---------------------------------------------------------------------
    def input(self, name: str, fmt: QFormat):
        return self._input(name, fmt)

    def gain(self, name: str):
        return self._gain(name, self.spec.gain_formats[name])

    def const(self, code: int, fmt: QFormat):
        return self._const(int(code), fmt)

    def state(self, name: str, fmt: QFormat):
        """The value a register held at the end of the previous sample (0 after reset)."""
        return self._state(name, fmt)

    def update(self, name: str, value) -> None:
        """Write a state register at the end of this sample."""
        self._update(name, value)

    def output(self, name: str, value) -> None:
        self._output(name, value)

    def _is_const(self, v) -> bool:
        return False

    def families(self) -> frozenset[str]:
        """The operation families this backend implements (its classes' ``FAMILY``)."""
        return _families(type(self))


@functools.cache
def _families(cls: type) -> frozenset[str]:
    """Once per backend class: the integer model asks at every sample it runs."""
    return frozenset(k.FAMILY for k in cls.__mro__ if "FAMILY" in vars(k))


class FuzzyRuleOps:
    """The fuzzy rule family (``"fuzzy_rules"``): the active sets of a triangular
    partition and the rule consequents' memory. A backend's class lists it after
    :class:`Ops` and implements ``_split``, ``_one_minus``, ``_rule_read`` and
    ``_rule_write``."""

    FAMILY = "fuzzy_rules"

    def split(self, u, n: int, t_fmt: QFormat, label: str):
        """Active sets of a triangular partition: index ``i0 = min(floor(u), n - 2)``
        and weight ``t = u - i0`` of the upper set (``t_fmt`` has u's fraction bits)."""
        assert t_fmt.frac == u.fmt.frac
        self._count("adders")
        return self._split(u, n, t_fmt, label)

    def one_minus(self, t, label: str):
        """``1 - t`` in t's format (an exact subtraction from a constant)."""
        self._count("adders")
        return self._one_minus(t, label)

    def rule_read(self, bank: str, iq, ix, corner: tuple[int, int]):
        """Consequent theta of rule (iq + corner[0], ix + corner[1]) of estimator ``bank``."""
        return self._rule_read(bank, iq, ix, corner, self.spec.formats["theta"])

    def rule_write(self, bank: str, iq, ix, corner: tuple[int, int], value) -> None:
        self._rule_write(bank, iq, ix, corner, value)



def fuzzy_input(ops: Ops, x, name: str):
    """Index of the lower active set and the two memberships (1 - t, t) of input ``x``."""
    spec = ops.spec
    p = spec.partitions[name]
    xf = spec.formats[p.input]
    d = ops.sub(x, ops.const(p.low, xf), p.span_fmt, f"{name}.d")  # clips x to the universe
    u = ops.mul(d, ops.const(p.inv_spacing, p.inv_fmt), p.u_fmt, f"{name}.u")
    index, t = ops.split(u, p.n, spec.formats["w"], f"{name}.t")
    return index, (ops.one_minus(t, f"{name}.1-t"), t)


def joint_datapath(ops: Ops) -> None:
    """One joint's control sample on ``ops``: reads the inputs, writes ``tau`` and ``s``.

    Inputs: ``q``, ``q_d`` (rad), ``qd``, ``qd_d`` (rad/s), ``qdd_d`` (rad/s^2).
    """
    spec, f = ops.spec, ops.spec.formats
    # The SMC-only datapath works with the negated surface -s (every difference taken
    # the other way round, at no cost): tau = -(K_D s + W sat(s/phi)) is then one sum,
    # K_D (-s) + W sat(-s/phi), with no negation after it.
    negated = not spec.estimators
    with ops.block("surface"):
        q, q_d = ops.input("q", f["q"]), ops.input("q_d", f["q"])
        qd_in, qd_d = ops.input("qd", f["qd"]), ops.input("qd_d", f["qd"])
        qdd_d = ops.input("qdd_d", f["qdd"])
        e = ops.sub(q_d, q, f["e"], "e") if negated else ops.sub(q, q_d, f["e"], "e")
        if spec.velocity == "difference":
            # Backward difference; the first sample after reset counts as rest,
            # as in the float controller.
            q_prev = ops.state("q_prev", f["q"])
            primed = ops.state("primed", QFormat(2, 0))
            dq = ops.sub(q, q_prev, f["dq"], "dq")
            rate, rate_fmt = spec.consts["rate"]
            diff = ops.mul(dq, ops.const(rate, rate_fmt), f["qd"], "qd_diff")
            v = ops.select(primed, diff, ops.const(0, f["qd"]), "qd_est")
            ops.update("q_prev", q)
            ops.update("primed", ops.const(1, QFormat(2, 0)))
        else:
            v = qd_in
        edot = ops.sub(qd_d, v, f["qd"], "edot") if negated else ops.sub(v, qd_d, f["qd"], "edot")
        lam = ops.gain("lambda")
        if negated:  # lambda e wide enough for any product: s alone clamps
            le = spec.formats["s"]
            extra = spec.gain_formats["lambda"].width + f["e"].width - le.width - (
                spec.gain_formats["lambda"].frac + f["e"].frac - le.frac)
            wide = QFormat(le.width + max(extra, 0), le.frac)
            s = ops.add(edot, ops.mul(lam, e, wide, "lambda_e"), f["s"], "s")
        else:
            s = ops.add(edot, ops.mul(lam, e, f["s"], "lambda_e"), f["s"], "s")
        if not negated:
            ops.output("s", s)
    if negated:
        with ops.block("surface record"):  # for the records only: no port reads it
            ops.output("s", ops.sub(ops.const(0, f["s"]), s, f["s"], "s_record"))
        with ops.block("switching"):
            sat = ops.mul(s, ops.gain("inv_phi"), f["sat"], "sat")
            ops.output("tau", ops.add(ops.mul(ops.gain("KD"), s, f["tau"], "KD_s"),
                                      ops.mul(ops.gain("W"), sat, f["tau"], "W_sat"),
                                      f["tau"], "tau"))
        return
    with ops.block("switching"):
        sat = ops.mul(s, ops.gain("inv_phi"), f["sat"], "sat")
        smc = ops.add(ops.mul(ops.gain("KD"), s, f["tau"], "KD_s"),
                      ops.mul(ops.gain("W"), sat, f["tau"], "W_sat"), f["tau"], "smc")
    with ops.block("estimator inputs"):
        iq, wq = fuzzy_input(ops, q, "q")
        seconds = {}
        if "F1" in spec.estimators:
            seconds["F1"] = v
        if "F2" in spec.estimators:
            seconds["F2"] = ops.sub(qdd_d, ops.mul(lam, edot, f["qdd"], "lambda_edot"),
                                    f["qdd"], "qdd_r")
        if "F3" in spec.estimators:
            seconds["F3"] = _acceleration(ops, v)
    with ops.block("adaptation"):
        g = ops.mul(ops.gain("gamma_dt"), s, f["adapt"], "gamma_s")
    F = None
    for name in spec.estimators:
        with ops.block(f"estimator {name}"):
            ix, wx = fuzzy_input(ops, seconds[name], name)
            Fe = None
            for corner in CORNERS:
                w = ops.mul(wq[corner[0]], wx[corner[1]], f["w"], f"{name}.w")
                theta = ops.rule_read(name, iq, ix, corner)
                term = ops.mul(theta, w, f["tau"], f"{name}.theta_w")
                Fe = term if Fe is None else ops.add(Fe, term, f["tau"], f"{name}.F")
                with ops.block("adaptation"):
                    step = ops.mul(g, w, f["adapt"], f"{name}.gamma_s_w")
                    ops.rule_write(name, iq, ix, corner,
                                   ops.sub(theta, step, f["theta"], f"{name}.theta"))
            F = Fe if F is None else ops.add(F, Fe, f["tau"], "F")
    with ops.block("switching"):
        ops.output("tau", ops.sub(F, smc, f["tau"], "tau"))


def _acceleration(ops: Ops, v):
    """qdd: a first-order low-pass of the velocity's backward difference (F3's input)."""
    spec, f = ops.spec, ops.spec.formats
    qd_prev = ops.state("qd_prev", f["qd"])
    qdd = ops.state("qdd", f["qdd"])
    rate, rate_fmt = spec.consts["rate"]
    gain, gain_fmt = spec.consts["accel_gain"]
    raw = ops.mul(ops.sub(v, qd_prev, f["dqd"], "dqd"), ops.const(rate, rate_fmt),
                  f["qdd_raw"], "qdd_raw")
    error = ops.sub(raw, qdd, f["qdd_raw"], "qdd_error")
    new = ops.add(qdd, ops.mul(error, ops.const(gain, gain_fmt), f["qdd"], "qdd_step"),
                  f["qdd"], "qdd")
    ops.update("qd_prev", v)
    ops.update("qdd", new)
    return new
