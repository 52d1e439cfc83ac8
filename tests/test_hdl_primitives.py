"""The narrowing primitive on its own: a clamp bounded by the range proof is the same
function as the full clamp over the proven range, and is smaller hardware."""

from __future__ import annotations

import pytest
from myhdl import block, delay, instance

from hdl_gen.rtl import primitives as p
from hdl_gen.toolchain import tools

CASES = [  # x bits, shift, floor, known range of x, y bits
    (24, 1, True, (-131_000, 131_067), 16),     # the SMC switching sum: 6 of 8 bits known
    (24, 1, False, (-131_000, 131_067), 16),    # the same, rounding half up
    (28, 10, True, (-50_000 * 1536, 49_150 * 1536), 18),
    (20, 0, True, (-40_000, 40_000), 16),       # no shift: the clamp alone
    (20, 3, False, (-1000, 1000), 16),          # the bound leaves nothing to test
]


def _expected(x: int, shift: int, floor: bool, width: int) -> int:
    hi = (1 << (width - 1)) - 1
    r = x >> shift if floor else ((x >> (shift - 1)) + 1) >> 1 if shift > 0 else x
    return min(max(r, -hi), hi)


def _codes(lo: int, hi: int) -> list[int]:
    """Both ends, every code near the clamp thresholds and zero, and a coarse sweep."""
    picks = {lo, hi, 0}
    for t in (1 << 15, 1 << 16, 1 << 17, 1 << 25, 1 << 26):
        picks.update(range(t - 4, t + 5))
        picks.update(range(-t - 4, -t + 5))
    picks.update(range(lo, hi + 1, max(1, (hi - lo) // 997)))
    return sorted(c for c in picks if lo <= c <= hi)


@pytest.mark.parametrize("xb, shift, floor, known, yb", CASES)
def test_a_clamp_bounded_by_the_range_proof_is_the_full_clamp_over_that_range(
        xb, shift, floor, known, yb):
    hi = (1 << (yb - 1)) - 1
    codes = _codes(*known)
    got: dict[bool, list[int]] = {}
    for bounded in (False, True):
        x, y = p.signed(xb), p.signed(yb)
        seen: list[int] = []

        @block
        def bench(x=x, y=y, seen=seen, bounded=bounded):
            dut = p.narrow(x, y, shift, -hi, hi, True, False, floor,
                           known if bounded else None)

            @instance
            def drive():
                for c in codes:
                    x.next = c
                    yield delay(1)
                    seen.append(int(y))

            return dut, drive

        sim = bench()
        sim.run_sim(quiet=True)
        sim.quit_sim()
        got[bounded] = seen
    want = [_expected(c, shift, floor, yb) for c in codes]
    assert got[False] == want
    assert got[True] == want


@pytest.mark.slow  # two Yosys runs
@pytest.mark.yosys
def test_the_bounded_clamp_is_smaller_hardware(tmp_path):
    """The SMC switching sum's clamp: with the bound it tests 3 bits, not 9, and Yosys
    prunes the adder bits nobody reads."""
    yosys = tools.find("yosys")
    if not yosys.found:
        pytest.fail("yosys is a pumactl dependency here")
    import subprocess

    cells = {}
    for bounded in (False, True):
        a, b, y = p.signed(16), p.signed(22), p.signed(16)
        dut = p.add(a, b, y, 0, 1, False, 1, -32767, 32767, False, True, True,
                    (-32768 - 2 * 49152, 32767 + 2 * 49150) if bounded else None)
        name = f"sum_{int(bounded)}"
        dut.convert(hdl="Verilog", path=str(tmp_path), name=name)
        subprocess.run(  # WASI: the tool sees the working folder only
            [*yosys.command, "-q", "-p", f"read_verilog {name}.v; "
             f"synth_xilinx -family xc3se -top {name}; tee -q -o {name}.stat stat"],
            cwd=tmp_path, capture_output=True, text=True, check=True)
        rows = [line.split() for line in (tmp_path / f"{name}.stat").read_text().splitlines()]
        cells[bounded] = sum(int(r[0]) for r in rows if len(r) == 2 and r[0].isdigit()
                             and r[1].startswith(("LUT", "MUXF", "MUXCY", "XORCY")))
    assert cells[True] < cells[False], cells
