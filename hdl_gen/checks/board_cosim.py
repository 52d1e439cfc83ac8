"""The board top cosimulated: GHDL runs its VHDL, the host code of :mod:`hdl_gen.host.hil`
drives it over a pty, the Python plant closes the loop.

:func:`run_board_cosim` converts :func:`hdl_gen.rtl.board_top.board_top` to VHDL, builds it
with cocotb's GHDL runner and runs :mod:`hdl_gen.checks.cocotb.board_bench`. Inside the
simulator, that test opens a pty pair: the host side is an ordinary
``serial.Serial`` on the pty's device, used by the *same* :func:`hdl_gen.host.hil.run`
that ``pumactl hil`` runs against a board; the other side is a UART model on the
board top's ``uart_in`` / ``uart_out`` pins (8N1 at ``divisor`` clock cycles per
bit). The model can flip one bit of a chosen byte in each direction, so a corrupted
request and a corrupted reply are both retried. The integer model's own closed loop
runs beside it, and every torque code is compared.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from hdl_gen.rtl.board_top import BOARD_ENTITY
from hdl_gen.rtl.convert import convert_board

ENV = "PUMACTL_BOARD_COSIM"
COSIM_DIVISOR = 4          # clock cycles per UART bit in the cosimulation (the least uart.py takes)
# (a fraction, e.g. Fraction(9, 2), runs the accumulator UART a 25 MHz board at 2 Mbaud has)


def run_board_cosim(config: str | Path, overrides: list[str], periods: int, folder: Path,
                    corrupt_request_byte: int | None = None,
                    corrupt_reply_byte: int | None = None, divisor=COSIM_DIVISOR) -> dict:
    """Cosimulate ``periods`` control periods through the board top at ``divisor`` clock
    cycles per UART bit (an int, or a :class:`fractions.Fraction`); return the test's
    JSON result (torque identity, link counts, status word).

    Raises
    ------
    RuntimeError
        If the cocotb test failed to run or failed.
    """
    from cocotb_tools.check_results import get_results

    from hdl_gen.checks.cosim import ghdl_runner
    from pumactl import spec

    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    overrides = [*overrides, "controller.arithmetic=fixed"]
    scenario = spec.load(config, overrides)
    convert_board(scenario, folder, "VHDL", divisor, heartbeat_bits=8)
    runner = ghdl_runner(folder, BOARD_ENTITY)
    out = folder / "board_cosim.json"
    if out.exists():
        out.unlink()
    request = {"config": str(Path(config).resolve()), "set": list(overrides),
               "periods": int(periods), "out": str(out), "divisor": float(divisor),
               "corrupt_request_byte": corrupt_request_byte,
               "corrupt_reply_byte": corrupt_reply_byte}
    results_xml = runner.test(test_module="hdl_gen.checks.cocotb.board_bench",
                              hdl_toplevel=BOARD_ENTITY,
                              test_args=["--std=08"], extra_env={ENV: json.dumps(request)},
                              build_dir=folder, test_dir=folder)
    _, failed = get_results(results_xml)
    if failed or not out.exists():
        raise RuntimeError(f"the cocotb board test failed ({failed} failed); see {folder}")
    return json.loads(out.read_text())


def request() -> dict:
    return json.loads(os.environ[ENV])
