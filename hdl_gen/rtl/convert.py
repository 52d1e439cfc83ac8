"""The RTL's conversion: one architecture of one spec (:class:`Design`), converted by
MyHDL to VHDL or Verilog (:func:`convert`), with the names MyHDL gives the control
signals the proofs read (:func:`names_at_conversion`).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from myhdl import Signal, intbv
from myhdl._Signal import _Signal

from hdl_gen.design.fixed import FixedSpec, from_scenario
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.rtl.board_top import BOARD_ENTITY, LEDS, board_top
from hdl_gen.rtl.top import ENTITY, instantiate, ports
from pumactl.spec import Scenario


@contextmanager
def names_at_conversion(signals: dict) -> Iterator[dict[str, object]]:
    """Record the Verilog names MyHDL gives ``signals`` (name -> Signal, or a list of them)
    during a conversion in the ``with`` body.

    MyHDL names every signal while it converts and clears the names when it is done;
    ``_Signal._clear`` is where they are cleared, so they are read there.
    """
    wanted = {}
    for key, value in signals.items():
        for i, sig in enumerate(value if isinstance(value, list) else [value]):
            if isinstance(sig, _Signal):
                wanted[id(sig)] = (key, i if isinstance(value, list) else None, len(sig))
    names: dict[str, object] = {}
    original = _Signal._clear

    def clear(self):
        found = wanted.get(id(self))
        if found is not None and self._name:
            key, index, width = found
            if index is None:
                names[key] = [self._name, width]
            else:
                names.setdefault(key, {})[index] = [self._name, width]
        original(self)

    _Signal._clear = clear
    try:
        yield names
    finally:
        _Signal._clear = original
    for key, value in list(names.items()):
        if isinstance(value, dict):
            names[key] = [value[i] for i in sorted(value)]
    for key, value in signals.items():
        if not isinstance(value, (list, _Signal)):
            names[key] = value  # figures (clear_depth, pass_cycles) as they are


@dataclass(frozen=True)
class Design:
    """One architecture of one spec: what ``top.controller_block`` is elaborated with."""

    spec: FixedSpec
    architecture: str
    pipeline: str
    gains: str
    multipliers: int = 8
    inputs: str = "registered"

    @classmethod
    def from_scenario(cls, scenario: Scenario, source: str = "<scenario>") -> Design:
        h = scenario.hdl
        return cls(from_scenario(scenario, source), h.architecture, h.pipeline, h.gains,
                   h.multipliers, h.inputs)

    def options(self) -> dict:
        return {"architecture": self.architecture, "pipeline": self.pipeline,
                "gains": self.gains, "multipliers": self.multipliers,
                "input_mode": self.inputs}


def convert(design: Design, folder: Path, hdl: str) -> dict:
    """Convert the design to ``hdl`` ("VHDL" or "Verilog") in ``folder``; return the
    elaboration report (operator counts, stages, latency, register bits) and, under
    ``probes``, the emitted names of the control signals :mod:`hdl_gen.checks.proof` reads."""
    report: dict = {}
    probes: dict = {}
    dut = instantiate(design.spec, ports(design.spec), report=report, probes=probes,
                      **design.options())
    with warnings.catch_warnings(), names_at_conversion(probes) as names:
        warnings.simplefilter("ignore")  # MyHDL warns about every unread port bit
        kwargs = {"testbench": False} if hdl == "Verilog" else {}
        dut.convert(hdl=hdl, path=str(folder), name=ENTITY, **kwargs)
    report["probes"] = names
    return report


def convert_board(scenario, folder: Path, hdl: str, divisor, heartbeat_bits: int = 24,
                  button_active_low: bool = True, led_active_low: bool = False) -> dict:
    """Convert the board top of ``scenario`` to ``hdl`` in ``folder``; return the core's
    elaboration report."""
    design = Design.from_scenario(scenario)
    report: dict = {}
    sig = [Signal(bool(0)), Signal(bool(1)), Signal(bool(1)), Signal(bool(1)),
           Signal(intbv(0)[LEDS:])]
    top = board_top(*sig, spec=design.spec, divisor=divisor, heartbeat_bits=heartbeat_bits,
                    button_active_low=button_active_low, core_options=design.options(),
                    report=report, led_active_low=led_active_low)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MyHDL warns about every unread port bit
        kwargs = {"testbench": False} if hdl == "Verilog" else {}
        top.convert(hdl=hdl, path=str(folder), name=BOARD_ENTITY, initial_values=True,
                    **kwargs)
    return report
