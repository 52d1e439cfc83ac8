"""The square-root family (``"sqrt"``): one new primitive, in every backend, in one place.

``ops.sqrt(a, fmt, label)`` is ``floor(sqrt(max(a, 0)))`` of a value ``a`` in the
format ``fmt``, saturated to ``fmt``'s top (a clamp counts as a saturation of ``label``,
as a narrowing's does). In codes: with ``k = 2 fmt.frac - a.fmt.frac``, the radicand is
``X = max(a, 0) << k`` (``>> -k`` when k < 0, a floor: floor(sqrt(x)) is
isqrt(floor(x)) for x >= 0) and the result ``isqrt(X)``, exact. A law that needs it
names the family (:attr:`hdl_gen.design.law.DatapathLaw.families`).

What each backend does with it, here and nowhere else:

- the integer model (:class:`NumpySqrt`, a mixin of ``NumpyOps``): ``isqrt`` on int64
  arrays, the float root corrected to the exact integer one;
- the RTL (:class:`MyHDLSqrt`, of ``MyHDLOps``): :func:`isqrt_rtl`, the digit-by-digit
  (restoring) root, one result bit per step, pipelined STEPS_PER_STAGE steps a cycle;
- the op graph (:class:`GraphSqrt`, of ``GraphOps``) and what reads it: the node kind
  ``"sqrt"`` with its latency on the serial schedule, its line in the generated numba
  model, its interval for the range proof and its hardware on the serial datapath,
  registered with :func:`hdl_gen.design.families.primitive`.

``tests/test_hdl_sqrt.py`` holds the three (and the compiled model) bit-identical.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from hdl_gen.design.families import Primitive, primitive
from hdl_gen.design.fixed import QFormat

FAMILY = "sqrt"


def radicand_shift(a_fmt: QFormat, fmt: QFormat) -> int:
    """k: the radicand is a << k (a >> -k) so that its integer root is in ``fmt``."""
    return 2 * fmt.frac - a_fmt.frac


def radicand_bits(a_fmt: QFormat, k: int) -> int:
    """Bits of the (non-negative) radicand: a's magnitude bits, shifted."""
    return max(a_fmt.width - 1 + k, 1)


def isqrt_codes(x: np.ndarray) -> np.ndarray:
    """floor(sqrt(x)) of int64 codes x >= 0, exact (the float root is within one of it
    for every x below 2**62; two corrections each way make it exact)."""
    x = np.asarray(x, dtype=np.int64)
    r = np.floor(np.sqrt(x.astype(np.float64))).astype(np.int64)
    for _ in range(2):
        r = np.where(r * r > x, r - 1, r)
        r = np.where((r + 1) * (r + 1) <= x, r + 1, r)
    return r


class SqrtOps:
    """The family's public operation (listed after ``Ops`` in a backend's bases)."""

    FAMILY = FAMILY

    def sqrt(self, a, fmt: QFormat, label: str):
        """floor(sqrt(max(a, 0))) in ``fmt``, saturated to its top."""
        k = radicand_shift(a.fmt, fmt)
        self._count("square roots")
        self._intermediate(radicand_bits(a.fmt, k) + 1, label)
        return self._sqrt(a, k, fmt, label)


class NumpySqrt(SqrtOps):
    """The integer model's square root."""

    def _sqrt(self, a, k, fmt, label):
        from hdl_gen.design.fixed import fold_extreme

        x = np.maximum(a.value, 0)
        x = x << k if k >= 0 else x >> -k
        r = isqrt_codes(x)
        if self.extremes is not None:  # the root before its clamp (hdl-ranges)
            fold_extreme(self.extremes, label, fmt, float(np.max(r)) * 2.0 ** -fmt.frac)
        clipped = np.minimum(r, fmt.hi_int)
        self._saturated(label, clipped != r)
        return type(a)(clipped, fmt)  # the model's value type (Fx)


# Result bits per pipeline stage of the RTL root: each is a subtraction and a compare
# of the radicand's width. Chosen by measurement on the LFE5U-85F (the super-twisting
# example, 18-bit words, 17 steps, 50 MHz over 5 seeds): all 17 in one cycle routed at
# 14.5 MHz; 4 a cycle at 50.0 to 51.7 MHz (one seed missed by 0.00 ns); 3 a cycle below.
STEPS_PER_STAGE = 3


def root_steps(a_fmt: QFormat, k: int) -> int:
    """Result bits the root computes: half the (even) radicand bits."""
    bits = radicand_bits(a_fmt, k)
    return (bits + (bits & 1)) // 2


def stages(a_fmt: QFormat, k: int) -> int:
    """Pipeline stages of the RTL root (its latency in cycles on the serial schedule)."""
    return -(-root_steps(a_fmt, k) // STEPS_PER_STAGE)


def isqrt_rtl(clk, x, y, shift: int, hi: int) -> tuple:
    """The instance (block, *arguments) of y = min(floor(sqrt(max(x, 0) << shift)), hi):
    the digit-by-digit root of the radicand, one result bit per step (a subtraction and
    a compare each), STEPS_PER_STAGE steps a clock cycle, so y follows x by
    ``stages(...) - 1`` cycles. ``shift`` < 0 shifts right."""
    steps = root_steps(QFormat(len(x), 0), shift)
    return (_isqrt_block(shift >= 0), clk, x, y, abs(shift), hi, 2 * steps, steps)


@functools.cache
def _isqrt_block(left: bool):
    """The MyHDL blocks (myhdl is imported with the RTL, not with the integer model)."""
    from myhdl import Signal, always, always_comb, block, intbv

    @block
    def prepare(x, radicand, shift):
        """The radicand: max(x, 0), widened, then shifted (a shift keeps the width)."""
        width = len(radicand)

        @always_comb
        def widen():
            v = intbv(0)[width:]
            if x > 0:
                v[:] = x
                if left:
                    v[:] = v << shift
                else:
                    v[:] = v >> shift
            radicand.next = v

        return widen

    @block
    def steps_of(rad, part_in, res_in, part_out, res_out, first, count, bits):
        """Result bits first .. first + count - 1 of the root (VHDL reserves rem: the
        remainder is "partial"; every variable one width, as VHDL keeps an operand's)."""
        width = len(part_in)

        @always_comb
        def step():
            partial = intbv(0)[width:]
            result = intbv(0)[width:]
            trial = intbv(0)[width:]
            partial[:] = part_in
            result[:] = res_in
            for i in range(count):
                partial[:] = (partial << 2) | ((rad >> (bits - 2 - 2 * (first + i))) & 3)
                trial[:] = (result << 2) | 1
                if partial >= trial:
                    partial[:] = partial - trial
                    result[:] = (result << 1) | 1
                else:
                    result[:] = result << 1
            part_out.next = partial
            res_out.next = result

        return step

    @block
    def hold(clk, a, b, c, qa, qb, qc):
        @always(clk.posedge)
        def reg():
            qa.next = a
            qb.next = b
            qc.next = c

        return reg

    @block
    def saturate(res, y, hi):
        @always_comb
        def out():
            if res > hi:
                y.next = hi
            else:
                y.next = res

        return out

    @block
    def isqrt(clk, x, y, shift, hi, bits, steps):
        width = max(bits, len(x) - 1) + 2

        def word():
            return Signal(intbv(0)[width:])

        rad, part, res = word(), word(), word()
        parts = [prepare(x, rad, shift)]
        first = 0
        while first < steps:
            count = min(STEPS_PER_STAGE, steps - first)
            part_out, res_out = word(), word()
            parts.append(steps_of(rad, part, res, part_out, res_out, first, count, bits))
            first += count
            if first < steps:  # a pipeline register between stages
                rad_q, part, res = word(), word(), word()
                parts.append(hold(clk, rad, part_out, res_out, rad_q, part, res))
                rad = rad_q
            else:
                part, res = part_out, res_out
        parts.append(saturate(res, y, hi))
        return parts

    return isqrt


class MyHDLSqrt(SqrtOps):
    """The RTL's square root, at its operand's stage (a register after it when every op
    is pipelined)."""

    def _sqrt(self, a, k, fmt, label):
        st = 0 if a.stage is None else a.stage
        x = self.at(a, st)
        self._count("adders", root_steps(a.fmt, k))
        return self._result(fmt, st, self._reg_after("add"),
                            lambda out: isqrt_rtl(self.clk, x, out, k, fmt.hi_int),
                            inner_stages=stages(a.fmt, k) - 1)


class GraphSqrt(SqrtOps):
    """The op graph's square root: a ``"sqrt"`` node."""

    def _sqrt(self, a, k, fmt, label):
        return type(a)(self._node("sqrt", fmt, (a,), label, shift=k, stages=stages(a.fmt, k)),
                       fmt)  # a GVal


# --- what reads the graph: registered as the node kind "sqrt" -----------------------------

def _emit(v: str, args: list[str], node, label_index: int, member: bool) -> list[str]:
    """The generated numba model's lines (the float root corrected, as isqrt_codes; its
    clamp counted, and in a member's model its largest root kept, as NumpySqrt does)."""
    k, hi, a = node.params["shift"], node.fmt.hi_int, args[0]
    shifted = f"(({a} if {a} > 0 else 0) << {k})" if k >= 0 else \
        f"(({a} if {a} > 0 else 0) >> {-k})"
    return [f"{v}_x = {shifted}",
            f"{v} = np.int64(np.floor(np.sqrt(np.float64({v}_x))))",
            *[line for _ in range(2) for line in (
                f"if {v} * {v} > {v}_x:", f"    {v} -= 1",
                f"if ({v} + 1) * ({v} + 1) <= {v}_x:", f"    {v} += 1")],
            *(["if ext_on:", f"    e = {v} * {2.0 ** -node.fmt.frac!r}",
               f"    if e > ext[{label_index}, i]:", f"        ext[{label_index}, i] = e"]
              if member else []),
            f"if {v} > {hi}:", f"    {v} = {hi}", f"    sat[{label_index}, i, j] += 1"]


def _bound(node, args: list[tuple[int, int]]) -> tuple[int, int]:
    """The root's interval: monotone in its operand."""
    (lo, hi), k = args[0], node.params["shift"]

    def root(x: int) -> int:
        x = max(x, 0)
        return math.isqrt(x << k if k >= 0 else x >> -k)

    return min(root(lo), node.fmt.hi_int), min(root(hi), node.fmt.hi_int)


def _serial(builder, node, args: list, t: int) -> None:
    """The serial datapath's square root: its own combinational root, read in cycle t."""
    from myhdl import Signal, intbv

    w = node.fmt.width
    y = Signal(intbv(0, min=-(1 << (w - 1)), max=1 << (w - 1)))
    builder._inst(*isqrt_rtl(builder.clk, args[0], y, node.params["shift"], node.fmt.hi_int))
    builder.counts["adders"] += root_steps(node.args[0].fmt, node.params["shift"])
    builder.result(node, "y", y, t + node.params["stages"] - 1)


primitive(Primitive("sqrt", latency=lambda node: node.params["stages"], emit=_emit,
                    bound=_bound, serial=_serial))
