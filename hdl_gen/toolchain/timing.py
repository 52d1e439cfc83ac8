"""A Spartan-3E Fmax *estimate* from the synthesised netlist.

Yosys has no delay data for the xc3se cells, so :func:`estimate` runs a small
static timing analysis of its own on ``netlist.json`` (``write_json`` after
``synth_xilinx -family xc3se``): every register-to-register path gets the sum of
its cells' delays from :data:`DELAY_MODEL`, plus a routing share, plus clock
to out and setup; the longest is the critical path and ``Fmax = 1 / delay``.

Where each delay comes from is part of the model (:data:`DELAY_MODEL`, printed
in every ``report.md``). The values are meant to be Xilinx DS312 ("Spartan-3E
FPGA Family: Data Sheet", Module 3, DC and Switching Characteristics), speed
grade -4. The stored public copies of DS312 that this project could search
hold its table of contents (Module 3 has "SLICE Timing" and "Multiplier
Timing" sections) and page 124 (the start of "Switching Characteristics",
Table 84), but not the SLICE or multiplier tables: those values were entered
from the data sheet without a copy to check them against here, and every one
is marked **unconfirmed**. The block RAM figures are the Spartan-3E's own,
confirmed: DS312 v4.2 (December 14, 2018), Table 103 "Block RAM Timing", p. 139,
speed grade -4, with a setup time for each of the RAM's pin classes (address,
data, enable, write enable: the write enable's is the longest).

Routing is not in the netlist; the model adds it as a share of the path. The
estimate is reported as a band over routing shares 0.4 to 0.6 with 0.5 as its
central value; :func:`critical_path_split` reads the logic/routing split of
nextpnr's post-route critical path on a real device (:mod:`hdl_gen.toolchain.route`, the
report's measured figures), for each seed. :func:`estimate` takes another table,
so a user with the data sheet (or an ISE timing report) can replace any value.
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

_SLICE = "DS312 Module 3, SLICE Timing (CLB switching characteristics table)"
_MULT = "DS312 Module 3, Multiplier Timing (MULT18X18SIO table)"
_UNCONFIRMED = "table number and page not found in the stored copies: unconfirmed"
_DS312_BRAM = ("DS312 (v4.2, December 14, 2018) Spartan-3E, Table 103: Block RAM Timing, "
               "p. 139, speed grade -4 (stored public copy)")

# ns, speed grade -4: value, what it is, where it comes from, confirmed or not
DELAY_MODEL = {
    "T_ILO": (0.66, "LUT: F/G inputs to X/Y outputs", _SLICE, False),
    "T_CKO": (0.60, "flip-flop clock to XQ/YQ outputs", _SLICE, False),
    "T_AS": (0.46, "setup: F/G inputs to CLK (through a LUT)", _SLICE, False),
    "T_BYP": (0.10, "carry chain: CIN to COUT, per bit (MUXCY)", _SLICE, False),
    "T_OPCYF": (0.97, "carry entry: F input to COUT", _SLICE, False),
    "T_CINY": (0.88, "carry exit: CIN to Y output (XORCY)", _SLICE, False),
    "T_IF5": (0.79, "F/G inputs to the F5 output (MUXF5)", _SLICE, False),
    "T_F5INY": (0.40, "F5IN / FiIN to the next wide mux output (MUXF6..8)", _SLICE, False),
    "T_MULT": (4.88, "MULT18X18SIO combinatorial, A/B inputs to P outputs", _MULT, False),
    "T_BCKO": (2.82, "block RAM clock to DOUT", _DS312_BRAM, True),
    "T_BACK": (0.38, "block RAM setup: ADDR inputs to CLK", _DS312_BRAM, True),
    "T_BDCK": (0.23, "block RAM setup: DIN inputs to CLK", _DS312_BRAM, True),
    "T_BECK": (0.77, "block RAM setup: EN input to CLK (also used for SSR, which Table 103 "
               "does not list)", _DS312_BRAM, True),
    "T_BWCK": (1.26, "block RAM setup: WE input to CLK", _DS312_BRAM, True),
}


def ram_setup(pin: str, d: dict) -> float:
    """The block RAM's setup time (ns) for input ``pin`` (a RAMB16 port: ADDRA, DIA, DIPA,
    ENA, WEA, SSRA, ... of either port), by its pin class (DS312 Table 103)."""
    if pin.startswith("ADDR"):
        return d["T_BACK"]
    if pin.startswith("DI"):  # DIA, DIB and the parity DIPA, DIPB
        return d["T_BDCK"]
    if pin.startswith("WE"):
        return d["T_BWCK"]
    return d["T_BECK"]  # EN, and SSR (not in Table 103: taken as the enable's)
DELAYS_S3E_4 = {k: v[0] for k, v in DELAY_MODEL.items()}
ROUTING_BAND = (0.4, 0.5, 0.6)  # low, central, high share of the path that is routing


def delay_sources() -> list[dict]:
    """The delay model as rows: symbol, ns, what, source, confirmed."""
    return [{"symbol": k, "ns": v, "what": what, "source": src
             + ("" if ok else f"; {_UNCONFIRMED}"), "confirmed": ok}
            for k, (v, what, src, ok) in DELAY_MODEL.items()]


# Cells whose output is a LUT's (an INV or BUF takes, or is absorbed into, one): the
# carry chain's entry T_OPCYF already runs from the LUT's F input, through the LUT.
_LUT_LIKE = ("LUT1", "LUT2", "LUT3", "LUT4", "INV", "BUF")


def cell_delay(cell_type: str, pin: str, d: dict, driver: str | None = None) -> float | None:
    """Delay (ns) from input ``pin`` to the output of a cell; None: not combinational.

    ``driver`` is the type of the cell that drives ``pin``: a MUXCY's select comes
    from the slice's F/G LUT, and DS312's ``T_OPCYF`` is "F input to COUT", the LUT
    included, so after a LUT (whose ``T_ILO`` is already on the path) only the rest,
    ``T_OPCYF - T_ILO``, is added; from anything else (a route-through LUT) all of it.
    """
    if cell_type.startswith("LUT"):
        return d["T_ILO"]
    if cell_type == "MUXCY":
        if pin == "CI":
            return d["T_BYP"]
        if pin == "S" and driver in _LUT_LIKE:
            return d["T_OPCYF"] - d["T_ILO"]
        return d["T_OPCYF"]
    if cell_type == "XORCY":
        return d["T_CINY"] if pin == "CI" else d["T_ILO"]
    if cell_type == "MUXF5":
        return d["T_IF5"]
    if cell_type.startswith("MUXF"):
        return d["T_F5INY"]
    if cell_type.startswith("MULT18X18"):
        return d["T_MULT"]
    if cell_type in ("INV", "BUF"):
        return d["T_ILO"]  # absorbed into a LUT at worst
    return None  # flip-flops, BUFG, I/O: path ends


def estimate(netlist: dict, top: str, delays: dict | None = None,
             routing_share: float = 0.5) -> dict:
    """The critical register-to-register path of a ``write_json`` netlist.

    Returns the estimated Fmax (MHz), the path delay (ns), its logic and
    routing parts, and the cells on the path by type.
    """
    d = DELAYS_S3E_4 if delays is None else delays
    module = next(m for k, m in netlist["modules"].items() if k.lstrip("\\") == top)
    driver: dict[int, tuple[str, str]] = {}  # bit -> (cell name, output pin)
    cells = module["cells"]
    for name, cell in cells.items():
        for pin, bits in cell["connections"].items():
            if cell["port_directions"].get(pin) == "output":
                for b in bits:
                    if isinstance(b, int):
                        driver[b] = (name, pin)
    arrival: dict[int, float] = {}
    via: dict[int, tuple[str, int | None]] = {}

    def _type_of(bit: int) -> str | None:
        name = driver.get(bit, (None, None))[0]
        return cells[name]["type"] if name in cells else None

    def arrive(bit) -> float:
        """Logic delay at ``bit`` since the last register (iterative, no recursion)."""
        if not isinstance(bit, int):
            return 0.0
        stack = [bit]
        while stack:
            b = stack[-1]
            if b in arrival:
                stack.pop()
                continue
            name, _ = driver.get(b, (None, None))
            cell = cells.get(name) if name else None
            if cell is None or cell_delay(cell["type"], "", d) is None:
                # a register output, a port or a constant; a block RAM's output comes
                # T_BCKO after the clock instead of T_CKO (added to every path below)
                ram = cell is not None and cell["type"].startswith("RAMB")
                arrival[b] = d["T_BCKO"] - d["T_CKO"] if ram else 0.0
                via[b] = (name or "port", None)
                stack.pop()
                continue
            pending = [x for pin, bits in cell["connections"].items()
                       if cell["port_directions"].get(pin) == "input"
                       for x in bits if isinstance(x, int) and x not in arrival]
            if pending:
                stack.extend(pending)
                continue
            best, best_from = 0.0, None
            for pin, bits in cell["connections"].items():
                if cell["port_directions"].get(pin) != "input":
                    continue
                for x in bits:
                    if isinstance(x, int):
                        t = arrival[x] + cell_delay(cell["type"], pin, d, _type_of(x))
                        if t > best:
                            best, best_from = t, x
            arrival[b] = best
            via[b] = (name, best_from)
            stack.pop()
        return arrival[bit]

    worst, worst_bit = 0.0, None
    for cell in cells.values():
        if cell_delay(cell["type"], "", d) is not None:
            continue
        ram = cell["type"].startswith("RAMB")
        if not (ram or cell["type"].startswith("FD")):
            continue
        for pin, bits in cell["connections"].items():
            if cell["port_directions"].get(pin) == "input" and not pin.startswith("CLK") \
                    and pin != "C":
                # a block RAM's own setup for this pin's class instead of T_AS
                setup = ram_setup(pin, d) - d["T_AS"] if ram else 0.0
                for b in bits:
                    t = arrive(b) + setup
                    if t > worst:
                        worst, worst_bit = t, b
    on_path: dict[str, int] = defaultdict(int)
    b = worst_bit
    while b is not None:
        name, prev = via.get(b, (None, None))
        if name in cells and prev is not None:
            on_path[cells[name]["type"]] += 1
        b = prev
    logic = d["T_CKO"] + worst + d["T_AS"]
    routing = logic * routing_share / (1.0 - routing_share)
    total = logic + routing
    band = {f"{r:.1f}": 1e3 * (1.0 - r) / logic for r in ROUTING_BAND}
    return {"fmax_mhz": 1e3 / total, "path_ns": total, "logic_ns": logic,
            "routing_ns": routing, "routing_share": routing_share,
            "fmax_band_mhz": band,
            "cells_on_path": dict(sorted(on_path.items())), "delays_ns": dict(d),
            "delay_sources": delay_sources() if delays is None else [],
            "source": "Xilinx DS312 (Spartan-3E data sheet), Module 3, speed grade -4; "
                      "see delay_sources for each value's citation and status"}


UNSOURCED_SPREAD = 0.25  # each value the stored DS312 copies do not show: bounded at +-25 %


def unsourced() -> list[str]:
    """The delay symbols whose value no stored copy of DS312 confirms."""
    return [row["symbol"] for row in delay_sources() if not row["confirmed"]]


def sensitivity(netlist: dict, top: str, spread: float = UNSOURCED_SPREAD) -> dict:
    """The estimate's Fmax with each unsourced delay at ``1 - spread`` and ``1 + spread``
    of its value (the others as they are), and with all of them at once: the range the
    unsourced values leave the estimate in, at the estimate's routing share (the
    routing share's own band is the estimate's ``fmax_band_mhz``).

    Returns
    -------
    dict
        ``per_value``: symbol -> [Fmax with it low, with it high] (MHz);
        ``fastest_mhz``, ``slowest_mhz``: every unsourced value low, every one high;
        ``spread``; ``unsourced``: the symbols.
    """
    base = dict(DELAYS_S3E_4)
    names = unsourced()

    def fmax(changes: dict, share: float = 0.5) -> float:  # the estimate's routing share
        d = {**base, **{k: base[k] * f for k, f in changes.items()}}
        return estimate(netlist, top, delays=d, routing_share=share)["fmax_mhz"]

    per = {k: [fmax({k: 1 - spread}), fmax({k: 1 + spread})] for k in names}
    return {"per_value": per, "spread": spread, "unsourced": names,
            "fastest_mhz": fmax(dict.fromkeys(names, 1 - spread)),
            "slowest_mhz": fmax(dict.fromkeys(names, 1 + spread))}


def verdict(slowest: float, fastest: float, goal: float) -> str:
    """``meets`` when even the slowest end reaches ``goal``, ``misses`` when even the
    fastest does not, else ``depends on unsourced values``."""
    if slowest >= goal:
        return "meets"
    if fastest < goal:
        return "misses"
    return "depends on unsourced values"


def estimate_file(folder: Path, top: str) -> dict:
    """:func:`estimate` of ``folder/netlist.json``, with its :func:`sensitivity` to the
    unsourced delays under ``sensitivity``."""
    netlist = json.loads((Path(folder) / "netlist.json").read_text())
    return {**estimate(netlist, top), "sensitivity": sensitivity(netlist, top)}


def critical_path_split(log: str) -> dict:
    """Logic and routing ns of the clock's register-to-register critical path in the
    last report nextpnr printed (after routing; not the cross-domain I/O paths)."""
    split = re.findall(r"Critical path report for clock [^\n]*\n(?:(?!Critical path)[^\n]*\n)*?"
                       r"Info: ([\d.]+) ns logic, ([\d.]+) ns routing", log)
    if not split:
        return {}
    logic, routing = (float(x) for x in split[-1])
    return {"critical_logic_ns": logic, "critical_routing_ns": routing,
            "routing_share": routing / (logic + routing)}
