"""The cocotb test of :mod:`hdl_gen.checks.board_cosim` (run inside GHDL by cocotb; not a pytest
module)."""

from __future__ import annotations

import json
import os
import time
import tty

import cocotb
import numpy as np
from cocotb.clock import Clock
from cocotb.task import bridge, resume
from cocotb.triggers import FallingEdge, RisingEdge, Timer

from hdl_gen.checks.board_cosim import request

CLOCK_NS = 10


class PtyUart:
    """The UART model on the board top's pins, bridged to the master side of a pty.

    ``corrupt_request_byte`` / ``corrupt_reply_byte``: the index (from 0) of the byte,
    host to board / board to host, whose bit 0 is flipped on the wire (once each)."""

    def __init__(self, dut, divisor: float, master: int, corrupt_request_byte,
                 corrupt_reply_byte) -> None:
        self.dut, self.master = dut, master
        self.divisor = round(divisor * CLOCK_NS)   # ns per bit (the rate exact at 1 ns)
        self.corrupt = {"request": corrupt_request_byte, "reply": corrupt_reply_byte}
        self.count = {"request": 0, "reply": 0}
        self.flipped = {"request": False, "reply": False}

    def _maybe_flip(self, way: str, byte: int) -> int:
        n = self.count[way]
        self.count[way] += 1
        if self.corrupt[way] is not None and n == self.corrupt[way]:
            self.flipped[way] = True
            return byte ^ 0x01
        return byte

    async def drive(self) -> None:
        """Host bytes onto uart_in: start bit, 8 data bits LSB first, stop bit."""
        dut, bit = self.dut, self.divisor
        dut.uart_in.value = 1
        while True:
            try:
                data = os.read(self.master, 4096)
            except BlockingIOError:
                data = b""
            if not data:
                await Timer(10 * bit, unit="ns")
                continue
            for byte in data:
                byte = self._maybe_flip("request", byte)
                for level in [0, *((byte >> k) & 1 for k in range(8)), 1]:
                    dut.uart_in.value = level
                    await Timer(bit, unit="ns")

    async def listen(self) -> None:
        """Bytes from uart_out, sampled at each bit's centre, to the host."""
        dut, bit = self.dut, self.divisor
        while True:
            await FallingEdge(dut.uart_out)
            await Timer(bit // 2, unit="ns")
            if int(dut.uart_out.value) != 0:
                continue
            byte = 0
            for k in range(8):
                await Timer(bit, unit="ns")
                byte |= int(dut.uart_out.value) << k
            await Timer(bit, unit="ns")
            os.write(self.master, bytes([self._maybe_flip("reply", byte)]))


class SimulatedPort:
    """The host's ``serial.Serial`` on the pty, with simulated time: GHDL is paused while
    the host thread runs, so a read that finds no byte first lets the simulator run
    ``step`` cycles (the time a real board would take), then reads again. Everything
    else is the real port."""

    def __init__(self, port, advance) -> None:
        self.port, self.advance = port, advance

    def write(self, data: bytes) -> int:
        n = self.port.write(data)
        self.port.flush()
        return n

    def read(self, n: int) -> bytes:
        data = self.port.read(n)
        if not data:
            self.advance()
            data = self.port.read(n)
        return data

    def reset_input_buffer(self) -> None:
        self.port.reset_input_buffer()


@cocotb.test()
async def board_closed_loop(dut):
    """Run hil.run (the host code of ``pumactl hil``) against the board top over a pty."""
    import serial

    from hdl_gen.checks.cosim import model_closed_loop, requested_scenario
    from hdl_gen.host import hil

    req = request()
    scenario = requested_scenario(req)
    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    uart = PtyUart(dut, req["divisor"], master, req["corrupt_request_byte"],
                   req["corrupt_reply_byte"])
    cocotb.start_soon(Clock(dut.clk, CLOCK_NS, unit="ns").start())
    dut.button.value = 1   # not pressed (active low); the power-on reset runs
    dut.uart_in.value = 1
    cocotb.start_soon(uart.drive())
    cocotb.start_soon(uart.listen())
    for _ in range(20):
        await RisingEdge(dut.clk)
    await Timer(1, unit="ns")

    @resume
    async def advance():
        await Timer(round(24 * req["divisor"] * CLOCK_NS), unit="ns")

    def host():
        # the same code as `pumactl hil --port ...` (Link, BoardController, run)
        port = serial.Serial(os.ttyname(slave), baudrate=hil.DEFAULT_BAUD, timeout=0)
        try:
            link = hil.Link(SimulatedPort(port, advance), timeout=30.0)
            return hil.run(scenario, link), link
        finally:
            port.close()

    started = time.perf_counter()
    (outcome, board), link = await bridge(host)()
    wall = time.perf_counter() - started
    model_codes, model_q = model_closed_loop(scenario)
    identical = bool(np.array_equal(model_codes, np.array(board.tau_codes))
                     and np.array_equal(model_q, outcome.result.q))
    from hdl_gen.design import regmap as rm

    last_status = rm.status_fields(board.statuses[-1]) if board.statuses else {}
    out = {"periods": len(board.tau_codes), "identical_to_model_closed_loop": identical,
           "link": link.stats.summary(), "status": last_status,
           "corrupted": uart.flipped, "run_status": str(outcome.result.status[0]),
           "wall_s": wall}
    with open(req["out"], "w") as fh:
        json.dump(out, fh, indent=2)
    assert identical, "the board's closed loop differs from the integer model's"
