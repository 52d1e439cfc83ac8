"""The Spartan-3E resource count and delay model on small hand-built netlists: the
inverters that take a LUT, the carry chain's entry, and the block RAM's setup per pin."""

from __future__ import annotations

import pytest

from hdl_gen.toolchain import synth, timing

D = timing.DELAYS_S3E_4


def netlist(cells: dict) -> dict:
    """A ``write_json`` netlist of module ``top`` from ``name: (type, {pin: (dir, bits)})``."""
    out = {}
    for name, (kind, pins) in cells.items():
        out[name] = {"type": kind,
                     "port_directions": {p: d for p, (d, _) in pins.items()},
                     "connections": {p: list(b) for p, (_, b) in pins.items()}}
    return {"modules": {"top": {"cells": out}}}


def ff(d_bit: int, q_bit: int) -> tuple:
    return ("FD", {"C": ("input", [1]), "D": ("input", [d_bit]), "Q": ("output", [q_bit])})


def test_an_inverter_in_front_of_a_carry_chain_takes_a_lut():
    n = netlist({
        "inv_s": ("INV", {"I": ("input", [10]), "O": ("output", [11])}),
        "inv_li": ("INV", {"I": ("input", [10]), "O": ("output", [12])}),
        "inv_lut": ("INV", {"I": ("input", [10]), "O": ("output", [13])}),  # feeds a LUT only
        "mux": ("MUXCY", {"S": ("input", [11]), "DI": ("input", [2]), "CI": ("input", [3]),
                          "O": ("output", [20])}),
        "xor": ("XORCY", {"LI": ("input", [12]), "CI": ("input", [3]), "O": ("output", [21])}),
        "lut": ("LUT2", {"I0": ("input", [13]), "I1": ("input", [2]), "O": ("output", [22])}),
    })
    assert synth.lut_inverters(n, "top") == 2
    cells = {"LUT2": 1, "INV": 3, "MUXCY": 1, "XORCY": 1}
    s = synth.summarize(cells, synth.lut_inverters(n, "top"))
    assert s["LUTs"] == 3 and s["INV (a LUT each)"] == 2
    assert synth.summarize(cells)["LUTs"] == 4  # without the netlist: every INV, the bound


def test_the_carry_entry_counts_the_lut_in_front_of_it_once():
    # FF -> LUT -> MUXCY.S -> COUT -> FF: DS312's T_OPCYF runs from the LUT's F input
    n = netlist({
        "a": ff(30, 10),
        "lut": ("LUT2", {"I0": ("input", [10]), "I1": ("input", [10]), "O": ("output", [11])}),
        "mux": ("MUXCY", {"S": ("input", [11]), "DI": ("input", [10]), "CI": ("input", [12]),
                          "O": ("output", [13])}),
        "b": ff(13, 30),
    })
    est = timing.estimate(n, "top", routing_share=0.5)
    assert est["logic_ns"] == pytest.approx(D["T_CKO"] + D["T_OPCYF"] + D["T_AS"])
    # a select straight from a register goes through the F LUT as a route-through: all of it
    n2 = netlist({
        "a": ff(30, 10),
        "mux": ("MUXCY", {"S": ("input", [10]), "DI": ("input", [10]), "CI": ("input", [12]),
                          "O": ("output", [13])}),
        "b": ff(13, 30),
    })
    assert timing.estimate(n2, "top")["logic_ns"] == pytest.approx(
        D["T_CKO"] + D["T_OPCYF"] + D["T_AS"])


@pytest.mark.parametrize(("pin", "setup"), [
    ("ADDRA", "T_BACK"), ("DIA", "T_BDCK"), ("DIPB", "T_BDCK"), ("ENA", "T_BECK"),
    ("WEA", "T_BWCK"), ("WEB", "T_BWCK"), ("SSRA", "T_BECK")])
def test_the_block_ram_setup_is_its_pin_classs_own(pin, setup):
    # FF -> RAM pin: clock to out, then the RAM's setup for this pin (its output unused).
    # The flip-flop's own setup set to 0, so that its D path (T_CKO + T_AS) cannot hide
    # a shorter RAM setup.
    d = {**D, "T_AS": 0.0}
    n = netlist({"a": ff(30, 10),
                 "ram": ("RAMB16_S18_S18", {"CLKA": ("input", [1]), pin: ("input", [10]),
                                            "DOA": ("output", [40])})})
    assert timing.estimate(n, "top", d)["logic_ns"] == pytest.approx(D["T_CKO"] + D[setup])
    assert timing.ram_setup(pin, D) == D[setup]
    # RAM -> FF: the RAM's clock to out, then the flip-flop's setup
    n = netlist({"ram": ("RAMB16_S18_S18", {"CLKA": ("input", [1]), "DOA": ("output", [40])}),
                 "b": ff(40, 30)})
    assert timing.estimate(n, "top")["logic_ns"] == pytest.approx(D["T_BCKO"] + D["T_AS"])


def test_the_block_ram_figures_are_ds312_table_103_speed_grade_4():
    rows = {r["symbol"]: r for r in timing.delay_sources()}
    for symbol, ns in {"T_BCKO": 2.82, "T_BACK": 0.38, "T_BDCK": 0.23, "T_BECK": 0.77,
                       "T_BWCK": 1.26}.items():
        assert rows[symbol]["ns"] == ns and rows[symbol]["confirmed"]
        assert "DS312 (v4.2, December 14, 2018)" in rows[symbol]["source"]
        assert "Table 103: Block RAM Timing, p. 139" in rows[symbol]["source"]
    assert max(D[s] for s in ("T_BACK", "T_BDCK", "T_BECK", "T_BWCK")) == D["T_BWCK"]


def test_an_unsourced_delay_is_bounded_and_the_verdict_says_so():
    """FF -> LUT -> MULT18X18SIO -> FF: T_MULT and T_ILO are unsourced. Each at +-25 %
    moves the estimate by what it contributes; all at once span the verdict's range."""
    n = netlist({
        "a": ff(50, 10),
        "lut": ("LUT1", {"I0": ("input", [10]), "O": ("output", [11])}),
        "mul": ("MULT18X18SIO", {"A": ("input", [11]), "P": ("output", [12])}),
        "b": ff(12, 50),
    })
    nominal = timing.estimate(n, "top")["fmax_mhz"]
    s = timing.sensitivity(n, "top")
    assert set(s["unsourced"]) >= {"T_MULT", "T_ILO", "T_CKO", "T_AS"}
    low, high = s["per_value"]["T_MULT"]
    assert low > nominal > high  # a shorter multiplier is a faster clock
    # the whole path: T_CKO + T_ILO + T_MULT + T_AS, doubled by a 0.5 routing share
    path = 2 * (D["T_CKO"] + D["T_ILO"] + D["T_MULT"] + D["T_AS"])
    assert nominal == pytest.approx(1e3 / path)
    assert s["slowest_mhz"] == pytest.approx(1e3 / (1.25 * path))
    assert s["fastest_mhz"] == pytest.approx(1e3 / (0.75 * path))
    assert timing.verdict(s["slowest_mhz"], s["fastest_mhz"], nominal) == \
        "depends on unsourced values"
    assert timing.verdict(s["slowest_mhz"], s["fastest_mhz"], 0.5 * nominal) == "meets"
    assert timing.verdict(s["slowest_mhz"], s["fastest_mhz"], 2 * nominal) == "misses"
