"""The accumulator UART (a bit time that is not a whole number of cycles, as a 25 MHz board
at 2 or 3 Mbaud needs): its transmitter's bit boundaries stay within half a cycle of the
ideal ones over a whole frame, and its receiver reads an ideal transmitter at that rate, and its
own transmitter, byte for byte."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from myhdl import ResetSignal, Signal, Simulation, StopSimulation, block, delay, instance, intbv

from hdl_gen.rtl import myhdl_frames  # noqa: F401
from hdl_gen.rtl.uart import uart_rx_fractional, uart_tx_fractional

RATES = [Fraction(25, 2), Fraction(25, 3), Fraction(27, 2)]


def _ideal_line(data: list[int], divisor: Fraction, idle: int = 30) -> list[int]:
    """The rx line, one value per clock cycle, of an ideal 8N1 transmitter at exactly
    ``divisor`` cycles a bit (each bit's edge at the cycle nearest its ideal time)."""
    bits: list[int] = []
    for byte in data:
        bits += [0] + [(byte >> k) & 1 for k in range(8)] + [1]
    line = [1] * idle
    start = len(line)
    for k, b in enumerate(bits):
        begin, end = (round(start + float(i * divisor)) for i in (k, k + 1))
        line += [b] * (end - begin)
    return line + [1] * (idle + 4 * int(divisor))


def _run(divisor: Fraction, data: list[int], source: str):
    num, den = divisor.numerator, divisor.denominator
    clk, reset = Signal(bool(0)), ResetSignal(1, active=1, isasync=False)
    line, rx_data, strobe = Signal(bool(1)), Signal(intbv(0)[8:]), Signal(bool(0))
    tx_data, send, busy = Signal(intbv(0)[8:]), Signal(bool(0)), Signal(bool(0))
    tx_line = Signal(bool(1))
    got, edges = [], []

    @block
    def bench():
        rx = uart_rx_fractional(clk, reset, line if source == "ideal" else tx_line, rx_data,
                                strobe, num, den)
        tx = uart_tx_fractional(clk, reset, tx_line, tx_data, send, busy, num, den)

        @instance
        def drive():
            reset.next = 1
            for _ in range(2):
                clk.next = 1
                yield delay(5)
                clk.next = 0
                yield delay(5)
            reset.next = 0
            pending = list(data)
            cycle, last = 0, tx_line.val
            waveform = _ideal_line(data, divisor) if source == "ideal" else None
            budget = int(len(data) * 12 * float(divisor)) + 200
            while cycle < budget and len(got) < len(data):
                if waveform is not None:
                    line.next = waveform[cycle] if cycle < len(waveform) else 1
                elif pending and not busy and not send:
                    tx_data.next, send.next = pending.pop(0), 1
                else:
                    send.next = 0
                clk.next = 1
                yield delay(5)
                clk.next = 0
                yield delay(5)
                if strobe:
                    got.append(int(rx_data))
                if tx_line.val != last:
                    edges.append(cycle)
                    last = tx_line.val
                cycle += 1
            raise StopSimulation

        return rx, tx, drive

    Simulation(bench()).run(quiet=1)
    return got, edges


@pytest.mark.parametrize("divisor", RATES, ids=str)
def test_the_receiver_reads_an_ideal_transmitter_at_a_fractional_rate(divisor):
    data = [int(x) for x in np.random.default_rng(3).integers(0, 256, 24)] + [0x00, 0xFF, 0x55]
    got, _ = _run(divisor, data, "ideal")
    assert got == data


@pytest.mark.parametrize("divisor", RATES, ids=str)
def test_the_transmitter_keeps_every_bit_edge_within_a_cycle(divisor):
    data = [0x55, 0xAA, 0x0F]  # an edge at every bit, then fewer
    got, edges = _run(divisor, data, "loopback")
    assert got == data
    # within a byte, every edge sits at the cycle nearest its ideal time from the start
    # bit's edge (within half a cycle), so the error never accumulates
    first = edges[0]
    for e in edges:
        if e - first >= 10 * float(divisor) - 1:  # the next byte's start bit: a new origin
            first = e
        bits = round(Fraction(e - first) / divisor)
        assert abs(e - first - bits * divisor) <= Fraction(1, 2), (e, first, bits)
