"""MyHDL primitives: each one is the hardware of one :class:`~hdl_gen.design.datapath.Ops` op.

Every arithmetic primitive computes its exact result into a signal wide enough
for it, then narrows: a rounding right shift written as
``((x >> (k - 1)) + 1) >> 1`` (equal to ``(x + 2**(k-1)) >> k`` for integers,
without a constant wider than VHDL's 32-bit integer), or with ``floor`` a plain
``x >> k`` (wiring, no adder), or an exact left shift, then a clamp to [lo, hi].
All signals are signed; all registers are clocked on the rising edge with a
synchronous, active-high reset where they have one.
"""

from __future__ import annotations

from myhdl import Signal, always, always_comb, block, intbv

from hdl_gen.design.datapath import Narrowing
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)


def signed(bits: int) -> Signal:
    """A signed signal of ``bits`` bits, reset value 0."""
    return Signal(intbv(0, min=-(1 << (bits - 1)), max=1 << (bits - 1)))


def bits_of(sig) -> int:
    return len(sig)


def range_bits(lo: int, hi: int) -> int:
    """The bits of the narrowest signed word holding every integer in [lo, hi]."""
    return max(2, (-lo - 1).bit_length() + 1 if lo < 0 else 1, hi.bit_length() + 1)


def _tested_bits(sig, known: tuple[int, int] | None) -> int:
    """How many of ``sig``'s low bits a clamp must test: all of them, or, when the range
    proof bounds ``sig`` to ``known``, only those the bound leaves free (the bits above
    are copies of the sign, and Yosys then prunes the carry chain that makes them)."""
    return bits_of(sig) if known is None else min(bits_of(sig), range_bits(*known))


@block
def narrow(x, y, shift: int, lo: int, hi: int, saturate: bool = True, wrap: bool = False,
           floor: bool = False, known: tuple[int, int] | None = None):
    """y = clamp(round(x / 2**shift), lo, hi); a negative shift is an exact left shift;
    ``floor``: ``x >> shift`` instead of rounding half up.

    ``known``: the range proof's bound on x (:func:`hdl_gen.design.graph.exact_ranges`); the
    clamp then tests only the bits it leaves free. The function is the same.

    ``saturate=False``: the range proof (:func:`hdl_gen.design.graph.intervals`) showed the
    rounded value is always within [lo, hi], so there is no clamp logic (MyHDL's
    simulator would still stop on a value outside y's range). ``wrap``: keep y's low bits
    instead (a shared multiplier's stage, whose inputs in the other ops' cycles are not
    its own; its result register listens only in its op's cycle)."""
    xb = bits_of(x)
    gens = []
    width = bits_of(y)
    full = hi == (1 << (width - 1)) - 1 and lo == -hi
    if shift > 0 and floor:
        rounded = signed(max(xb - shift, 2))

        @always_comb
        def truncate():
            rounded.next = x >> shift

        gens.append(truncate)
    elif shift > 0:
        coarse = signed(max(xb - shift + 1, 2))    # x >> (shift - 1)
        rounded = signed(max(xb - shift + 1, 2))   # (coarse + 1) >> 1 fits as many bits

        @always_comb
        def drop():
            coarse.next = x >> (shift - 1)

        @always_comb
        def round_up():
            rounded.next = (coarse + 1) >> 1

        gens += [drop, round_up]
        if full and saturate:  # decide the saturation from `coarse`, beside the carry chain
            coarse_known = None if known is None else tuple(v >> (shift - 1) for v in known)
            gens.append(round_saturate(coarse, rounded, y, lo, hi,
                                       _tested_bits(coarse, coarse_known)))
            return gens
    elif shift < 0:
        rounded = signed(xb - shift)

        @always_comb
        def widen():
            rounded.next = x << (-shift)

        gens.append(widen)
    else:
        rounded = x

    if saturate:
        rounded_known = None if known is None else tuple(
            Narrowing(shift, lo, hi, floor).drop(v) for v in known)  # monotone roundings
        gens.append(clamp(rounded, y, lo, hi, _tested_bits(rounded, rounded_known)))
    else:
        gens.append(low_bits(rounded, y) if wrap and bits_of(rounded) > width
                    else passthrough(rounded, y))
    return gens


@block
def low_bits(x, y):
    """y = the low len(y) bits of x, as a signed value (two's-complement wrap)."""
    width = bits_of(y)

    @always_comb
    def wire():
        y.next = x[width:].signed()

    return wire


@block
def passthrough(x, y):
    """y = x (x proven within y's range). A wider x gives its low bits: the same value
    once it settles, and a simulator that sees it out of range for a delta cycle (a
    stale operand upstream) does not stop."""
    width = bits_of(y)
    if bits_of(x) > width:
        @always_comb
        def wire():
            y.next = x[width:].signed()
    else:
        @always_comb
        def wire():
            y.next = x

    return wire


@block
def round_saturate(coarse, rounded, y, lo: int, hi: int, tested: int | None = None):
    """y = clamp(rounded, lo, hi) for the symmetric bounds of a W-bit y, where
    rounded = (coarse + 1) >> 1; the overflow is read off ``coarse``:
    rounded > hi iff coarse >= 2**W - 1, rounded < lo iff coarse <= -2**W.
    The select is ready when the rounding carry chain ends, not after it.
    ``tested``: coarse's bits above this are proven copies of its sign."""
    width = bits_of(y)
    cb = bits_of(coarse) if tested is None else tested
    if cb <= width:  # |coarse| < 2**(W-1): the rounded value always fits
        return passthrough(rounded, y)
    sign, top, low = cb - 1, cb, width          # bits [cb-1 .. W] and [W-1 .. 0]
    ones_top, ones_low = (1 << (top - low)) - 1, (1 << low) - 1
    over = Signal(bool(0))
    under = Signal(bool(0))

    @always_comb
    def detect():
        over.next = coarse[sign] == 0 and (coarse[top:low] != 0 or coarse[low:0] == ones_low)
        under.next = coarse[sign] == 1 and (coarse[top:low] != ones_top or coarse[low:0] == 0)

    @always_comb
    def select_out():
        if over:
            y.next = hi
        elif under:
            y.next = lo
        else:  # the low bits: a stale flag for a delta cycle must not stop a simulator
            y.next = rounded[width:].signed()

    return detect, select_out


@block
def clamp_power_of_two(x, y, k: int, tested: int | None = None):
    """y = min(max(x, -2**k), 2**k) (the exact +-1 of sat and the memberships).

    Also on bits, with no carry chain: x is in [-2**k, 2**k - 1] when its bits k and
    above are all equal; otherwise its sign says which bound (an x of exactly 2**k
    becomes 2**k either way). ``tested``: x's bits above this are copies of its sign."""
    xb = bits_of(x) if tested is None else tested
    if xb <= k + 1:  # x already lies in [-2**k, 2**k - 1]
        return passthrough(x, y)
    sign, ones, lo, hi = xb - 1, (1 << (xb - k)) - 1, -(1 << k), 1 << k
    width = bits_of(y)
    fits = Signal(bool(0))

    @always_comb
    def test():
        fits.next = x[xb:k] == 0 or x[xb:k] == ones

    @always_comb
    def saturate():
        if fits:  # x's low bits (a stale fits for a delta cycle must not stop a simulator)
            y.next = x[width:].signed()
        elif x[sign] == 0:
            y.next = hi
        else:
            y.next = lo

    return test, saturate


@block
def clamp(x, y, lo: int, hi: int, tested: int | None = None):
    """y = min(max(x, lo), hi).

    For the default symmetric bounds +-(2**(W-1) - 1) of a W-bit y, the test is
    on bits, not by comparison: x fits when its bits W-1 and above are all equal
    (and it is not -2**(W-1)). That needs no carry chain, which keeps the
    narrowing small and fast; a narrower x needs no clamp at all. ``tested``: the
    range proof showed x's bits above this are copies of its sign, so they are not
    tested (nor, once Yosys prunes them, computed)."""
    width = bits_of(y)
    xb = bits_of(x) if tested is None else tested
    full = hi == (1 << (width - 1)) - 1 and lo == -hi
    if full and xb < width:
        return passthrough(x, y)
    if full:
        sign, top, low = xb - 1, xb, width - 1   # bits [top-1 .. low] must agree
        ones = (1 << (top - low)) - 1

        @always_comb
        def saturate():
            if x[sign] == 0:
                if x[top:low] != 0:
                    y.next = hi
                else:
                    y.next = x[width:].signed()
            else:
                if x[top:low] != ones or x[low:0] == 0:
                    y.next = lo
                else:
                    y.next = x[width:].signed()

        return saturate
    if lo == -hi and hi > 0 and hi & (hi - 1) == 0:
        return clamp_power_of_two(x, y, hi.bit_length() - 1, tested)

    @always_comb
    def compare():
        if x > hi:
            y.next = hi
        elif x < lo:
            y.next = lo
        else:
            y.next = x

    return compare


@block
def multiply(a, b, y, shift: int, lo: int, hi: int, saturate: bool = True,
             floor: bool = False, known: tuple[int, int] | None = None):
    """y = narrow(a * b); ``b`` may be a Python int (a constant operand); ``known``: the
    range proof's bound on the product (see :func:`narrow`)."""
    b_bits = bits_of(b) if isinstance(b, type(a)) else max(abs(b), 1).bit_length() + 1
    product = signed(bits_of(a) + b_bits)

    @always_comb
    def mul():
        product.next = a * b

    if saturate and shift > 0 and isinstance(b, int) and b != 0:
        return mul, clamp_by_operand(a, b, product, y, shift, lo, hi, floor)
    return mul, narrow(product, y, shift, lo, hi, saturate, floor=floor, known=known)


def _ceil_div(n: int, d: int) -> int:
    return -((-n) // d)


@block
def clamp_by_operand(a, c: int, product, y, shift: int, lo: int, hi: int, floor: bool):
    """y = clamp(narrow(a * c), lo, hi) for a constant c, the clamp decided from ``a``.

    Whether the narrowed product passes a bound is a threshold on the operand alone:
    with ``r = 2**(shift-1)`` (0 with ``floor``), ``(a c + r) >> shift > hi`` iff
    ``a c >= (hi + 1) 2**shift - r``, and ``< lo`` iff ``a c < lo 2**shift - r``; for
    an integer ``a`` and c > 0 those are ``a >= ceil(T / c)`` (c < 0: the other way
    round). The comparators run beside the multiplier, so only the select follows it:
    the same function as :func:`narrow`, one LUT level after the product."""
    r = 0 if floor else 1 << (shift - 1)
    t_hi, t_lo = ((hi + 1) << shift) - r, (lo << shift) - r
    if c > 0:   # over: a c >= t_hi; under: a c < t_lo
        a_over, a_under = _ceil_div(t_hi, c), _ceil_div(t_lo, c)   # a >= a_over; a < a_under
    else:       # c < 0: over: a <= t_hi / c; under: a > t_lo / c
        a_over, a_under = t_hi // c, t_lo // c                      # a <= a_over; a > a_under
    over, under = Signal(bool(0)), Signal(bool(0))
    # narrow's own rounding, unclamped, into a word wide enough for any product
    rounded = signed(max(bits_of(product) - shift + (0 if floor else 1), 2))
    bound = (1 << (bits_of(rounded) - 1)) - 1
    drop = narrow(product, rounded, shift, -bound, bound, saturate=False, floor=floor)
    if c > 0:
        @always_comb
        def decide():
            over.next = a >= a_over
            under.next = a < a_under
    else:
        @always_comb
        def decide():
            over.next = a <= a_over
            under.next = a > a_under

    width = bits_of(y)

    @always_comb
    def select():
        # the product's low bits: in range whenever neither flag is set (a simulator may
        # see a stale product beside fresh flags for a delta cycle; it must not stop)
        if over:
            y.next = hi
        elif under:
            y.next = lo
        else:
            y.next = rounded[width:].signed()

    return [drop, decide, select]


@block
def multiply_registered(clk, a, b, y, shift: int, lo: int, hi: int, saturate: bool = True,
                        floor: bool = False, known: tuple[int, int] | None = None):
    """y = narrow(a * b) with a register on the raw product (the MULT18X18 output)."""
    b_bits = bits_of(b) if isinstance(b, type(a)) else max(abs(b), 1).bit_length() + 1
    product = signed(bits_of(a) + b_bits)
    held = signed(bits_of(a) + b_bits)

    @always_comb
    def mul():
        product.next = a * b

    @always(clk.posedge)
    def hold():
        held.next = product

    return mul, hold, narrow(held, y, shift, lo, hi, saturate, floor=floor, known=known)


@block
def add(a, b, y, shift_a: int, shift_b: int, subtract: bool, shift: int, lo: int, hi: int,
        reverse: bool = False, saturate: bool = True, floor: bool = False,
        known: tuple[int, int] | None = None):
    """y = narrow((a << shift_a) +- (b << shift_b)), or with ``reverse``
    narrow((b << shift_b) - (a << shift_a)); ``b`` may be a Python int; ``known``: the
    range proof's bound on the sum (see :func:`narrow`)."""
    constant = not isinstance(b, type(a))
    b_bits = max(abs(b), 1).bit_length() + 1 if constant else bits_of(b)
    total = signed(max(bits_of(a) + shift_a, b_bits + shift_b) + 1)
    sign = -1 if (subtract and not reverse) else 1
    if constant:
        c = b << shift_b  # folded here: VHDL has no shift of an integer literal
        if reverse:
            @always_comb
            def arith():
                total.next = c - (a << shift_a)
        else:
            bc = sign * c

            @always_comb
            def arith():
                total.next = (a << shift_a) + bc
    elif reverse:
        @always_comb
        def arith():
            total.next = (b << shift_b) - (a << shift_a)
    elif subtract:
        @always_comb
        def arith():
            total.next = (a << shift_a) - (b << shift_b)
    else:
        @always_comb
        def arith():
            total.next = (a << shift_a) + (b << shift_b)

    return arith, narrow(total, y, shift, lo, hi, saturate, floor=floor, known=known)


@block
def const_minus(c: int, b, y):
    """y = c - b (exact; c a Python int)."""
    @always_comb
    def sub():
        y.next = c - b

    return sub


@block
def split(u, index, t, frac: int, top: int):
    """index = min(u >> frac, top); t = u - (index << frac).

    One process, so that index and t never glitch out of their ranges."""
    top_scaled = top << frac

    @always_comb
    def active():
        if (u >> frac) > top:
            index.next = top
            t.next = u - top_scaled
        else:
            index.next = u >> frac
            t.next = u - ((u >> frac) << frac)

    return active


@block
def select(flag, a, b, y):
    """y = a if flag else b."""
    @always_comb
    def mux():
        if flag != 0:
            y.next = a
        else:
            y.next = b

    return mux


@block
def register(clk, d, q):
    """A free-running pipeline register (no reset: its valid bit travels beside it)."""
    @always(clk.posedge)
    def reg():
        q.next = d

    return reg


@block
def reset_register(clk, reset, d, q):
    """A register with a synchronous reset to 0 (the valid chain)."""
    @always(clk.posedge)
    def reg():
        if reset:
            q.next = 0
        else:
            q.next = d

    return reg


@block
def memory1(clk, reset, depth: int, lo: int, hi: int, ra, rd, we, wa, wd):
    """A register file of ``depth`` words (one per joint served), 1 synchronous read, 1 write."""
    cells = [Signal(intbv(0, min=lo, max=hi)) for _ in range(depth)]

    @always(clk.posedge)
    def read():
        rd.next = cells[ra]

    @always(clk.posedge)
    def write():
        if reset:
            for i in range(depth):
                cells[i].next = 0
        elif we:
            cells[wa].next = wd

    return read, write


@block
def pick3(sel, x0, x1, x2, y):
    """y = (x0, x1, x2)[sel]; the x may be signals or Python ints."""
    @always_comb
    def mux():
        if sel == 0:
            y.next = x0
        elif sel == 1:
            y.next = x1
        else:
            y.next = x2

    return mux


@block
def sel_bit(sel, bit, k: int):
    """bit = bit k of sel."""
    @always_comb
    def pick_bit():
        bit.next = sel[k]

    return pick_bit


def pick(sel, xs: list, y) -> list[tuple]:
    """y = xs[sel] for any count of joints, as recorded primitives ``(block, args)``
    (:func:`hdl_gen.rtl.top.realize` instantiates them); the xs may be signals or ints.

    Three are one :func:`pick3` (the multiplexer every 3-joint design was built and
    proven with, so their HDL does not move); another count is a balanced tree of 2:1
    :func:`select` on the bits of ``sel``, LSB first (``ceil(log2 n)`` levels: 3 for 6
    joints), ``sel`` never past the last x."""
    if len(xs) == 3:
        return [(pick3, (sel, *xs, y))]
    if len(xs) == 1:
        return [(passthrough, (xs[0], y))]
    items, level, k = [], list(xs), 0
    while len(level) > 1:
        bit = Signal(bool(0))
        items.append((sel_bit, (sel, bit, k)))
        nxt = []
        for i in range(0, len(level) - 1, 2):
            out = y if len(level) == 2 else signed(len(y))
            items.append((select, (bit, level[i + 1], level[i], out)))
            nxt.append(out)
        if len(level) % 2:
            nxt.append(level[-1])
        level, k = nxt, k + 1
    return items


def joint_counter_max(joints: int) -> int:
    """The exclusive bound of a joint counter's intbv: the next power of two, at least 4
    (so 3 joints keep the 2-bit counter they were built with)."""
    return max(4, 1 << (joints - 1).bit_length())


@block
def ram(clk, depth: int, lo: int, hi: int, ra, rd, we, wa, wd):
    """``depth`` words, one synchronous read and one write per cycle, no reset: the
    shape synthesis maps to distributed (LUT) RAM or block RAM."""
    cells = [Signal(intbv(0, min=lo, max=hi)) for _ in range(depth)]

    @always(clk.posedge)
    def write():
        if we:
            cells[wa].next = wd

    @always(clk.posedge)
    def read():
        rd.next = cells[ra]

    return write, read


@block
def ram_write_port(clear, clear_addr, we_in, wa_in, wd_in, we, wa, wd):
    """While ``clear`` is 1 the port writes 0 at ``clear_addr`` (the reset sweep)."""
    @always_comb
    def port():
        if clear:
            we.next = 1
            wa.next = clear_addr
            wd.next = 0
        else:
            we.next = we_in
            wa.next = wa_in
            wd.next = wd_in

    return port


@block
def bank_address(iq, ix, jid, address, row_offset: int, col_offset: int, columns: int,
                 per_joint: int):
    """Word of rule bank (pa, pb) holding the active rule of its parity:
    ((iq + 1 - pa) >> 1) * columns + ((ix + 1 - pb) >> 1) [+ jid * per_joint]."""
    if isinstance(jid, int):
        @always_comb
        def index():
            address.next = ((iq + row_offset) >> 1) * columns + ((ix + col_offset) >> 1)
    else:
        @always_comb
        def index():
            address.next = (((iq + row_offset) >> 1) * columns + ((ix + col_offset) >> 1)
                            + jid * per_joint)
    return index


@block
def low_bit(x, bit):
    """bit = x & 1 (the parity of a set index)."""
    @always_comb
    def parity():
        bit.next = x[0]

    return parity


@block
def cross4(pi, pj, d00, d01, d10, d11, y, flip_i: bool, flip_j: bool):
    """y = d[pi ^ flip_i][pj ^ flip_j]: steers the four rule banks to the four corners
    (or the corners to the banks: the map is its own inverse)."""
    @always_comb
    def pick():
        if pi == flip_i:
            if pj == flip_j:
                y.next = d00
            else:
                y.next = d01
        else:
            if pj == flip_j:
                y.next = d10
            else:
                y.next = d11

    return pick


@block
def state_register(clk, reset, we, d, q):
    @always(clk.posedge)
    def reg():
        if reset:
            q.next = 0
        elif we:
            q.next = d

    return reg


@block
def enable_register(clk, en, d, q):
    """q takes d in the cycles en is 1 (no reset: written before it is read)."""
    @always(clk.posedge)
    def reg():
        if en:
            q.next = d

    return reg


@block
def match_enable(valid, sel, en, value: int):
    """en = valid and sel == value: a per-joint write enable (sel the joint), or the
    enable of one cycle of a schedule (sel the cycle counter)."""
    @always_comb
    def enable():
        en.next = valid and sel == value

    return enable
