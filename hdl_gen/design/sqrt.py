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
  (restoring) root, combinational, one result bit per step;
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
        hits = np.broadcast_to(clipped != r, self._shape)
        if label in self.saturations:
            self.saturations[label] += hits
        else:
            self.saturations[label] = hits.astype(np.int64)
        return type(a)(clipped, fmt)  # the model's value type (Fx)


def isqrt_rtl(x, y, shift: int, hi: int) -> tuple:
    """The instance (block, *arguments) of y = min(floor(sqrt(max(x, 0) << shift)), hi),
    combinational: the digit-by-digit root of the radicand, one result bit per step (a
    subtraction and a compare each). ``shift`` < 0 shifts right."""
    bits = radicand_bits(QFormat(len(x), 0), shift)
    bits += bits & 1                      # an even number of radicand bits
    return (_isqrt_block(shift >= 0), x, y, abs(shift), hi, bits, bits // 2)


@functools.cache
def _isqrt_block(left: bool):
    """The MyHDL block (myhdl is imported with the RTL, not with the integer model)."""
    from myhdl import always_comb, block, intbv

    @block
    def isqrt(x, y, shift, hi, bits, steps):
        # every variable one width, enough for x and for the radicand (VHDL keeps an
        # operand's width through a shift)
        width = max(bits, len(x) - 1) + 2

        @always_comb
        def root():
            # (VHDL reserves rem: the remainder is "partial")
            radicand = intbv(0)[width:]
            if x > 0:
                radicand[:] = x  # widened first, then shifted (a shift keeps the width)
                if left:
                    radicand[:] = radicand << shift
                else:
                    radicand[:] = radicand >> shift
            partial = intbv(0)[width:]
            result = intbv(0)[width:]
            trial = intbv(0)[width:]
            for i in range(steps):
                partial[:] = (partial << 2) | ((radicand >> (bits - 2 - 2 * i)) & 3)
                trial[:] = (result << 2) | 1
                if partial >= trial:
                    partial[:] = partial - trial
                    result[:] = (result << 1) | 1
                else:
                    result[:] = result << 1
            if result > hi:
                y.next = hi
            else:
                y.next = result

        return root

    return isqrt


class MyHDLSqrt(SqrtOps):
    """The RTL's square root, at its operand's stage (a register after it when every op
    is pipelined)."""

    def _sqrt(self, a, k, fmt, label):
        st = 0 if a.stage is None else a.stage
        x = self.at(a, st)
        self._count("adders", (radicand_bits(a.fmt, k) + 1) // 2)
        return self._result(fmt, st, self._reg_after("add"),
                            lambda out: isqrt_rtl(x, out, k, fmt.hi_int))


class GraphSqrt(SqrtOps):
    """The op graph's square root: a ``"sqrt"`` node."""

    def _sqrt(self, a, k, fmt, label):
        return type(a)(self._node("sqrt", fmt, (a,), label, shift=k), fmt)  # a GVal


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
    builder._inst(*isqrt_rtl(args[0], y, node.params["shift"], node.fmt.hi_int))
    builder.counts["adders"] += (radicand_bits(node.args[0].fmt, node.params["shift"]) + 1) // 2
    builder.result(node, "y", y, t)


primitive(Primitive("sqrt", latency=1, emit=_emit, bound=_bound, serial=_serial))
