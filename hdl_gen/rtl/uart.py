"""A UART receiver and transmitter in MyHDL: 8 data bits, no parity, 1 stop bit (8N1).

``divisor`` is clock cycles per bit (clock frequency / baud rate, an integer: the
baud error is then ``|f_clk / divisor - baud| / baud``, which the board's entry keeps
under 1 %). The receiver resynchronises on every start bit and samples each bit at
its centre, so its tolerance is the usual ±4 % of an 8N1 frame, shared between both
ends' clocks.
"""

from __future__ import annotations

from myhdl import Signal, always, block, concat, intbv

from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)


@block
def uart_rx(clk, reset, rx, data, strobe, divisor: int):
    """``strobe`` pulses one cycle with ``data`` (8 bits) after each received byte's stop
    bit; a start bit that is gone at its centre is a glitch and ignored."""
    if divisor < 4:
        raise ValueError(f"UART divisor {divisor}: at least 4 clock cycles per bit")
    sync = Signal(intbv(3)[2:])          # two flip-flops against metastability
    count = Signal(intbv(0, min=0, max=divisor + divisor // 2 + 1))
    bit = Signal(intbv(0, min=0, max=10))
    shift = Signal(intbv(0)[8:])
    busy = Signal(bool(0))

    @always(clk.posedge)
    def receive():
        sync.next = concat(sync[0], rx)
        strobe.next = 0
        if reset:
            busy.next = 0
            count.next = 0
            bit.next = 0
        elif not busy:
            if not sync[1]:              # a falling edge: the start bit's first cycle
                busy.next = 1
                count.next = divisor // 2
                bit.next = 0
        elif count != 0:
            count.next = count - 1
        else:
            count.next = divisor - 1
            if bit == 0:
                if sync[1]:              # not low at its centre: a glitch
                    busy.next = 0
                else:
                    bit.next = 1
            elif bit < 9:
                shift.next = concat(sync[1], shift[8:1])
                bit.next = bit + 1
            else:                        # the stop bit's centre
                busy.next = 0
                if sync[1]:
                    data.next = shift
                    strobe.next = 1

    return receive


@block
def uart_tx(clk, reset, tx, data, send, busy, divisor: int):
    """A one-cycle ``send`` while ``busy`` is 0 transmits ``data``; ``busy`` stays 1 until
    the stop bit has been sent."""
    count = Signal(intbv(0, min=0, max=divisor))
    bit = Signal(intbv(0, min=0, max=10))
    shift = Signal(intbv(0x3FF)[10:])  # stop bit, 8 data bits (LSB first), start bit

    @always(clk.posedge)
    def transmit():
        if reset:
            busy.next = 0
            tx.next = 1
        elif not busy:
            tx.next = 1
            if send:
                shift.next = concat(True, data, False)
                busy.next = 1
                count.next = divisor - 1
                bit.next = 0
                tx.next = 0
        elif count != 0:
            count.next = count - 1
        else:
            count.next = divisor - 1
            if bit == 9:
                busy.next = 0
                tx.next = 1
            else:
                bit.next = bit + 1
                tx.next = shift[1]
                shift.next = shift >> 1

    return transmit


# A bit time that is not a whole number of clock cycles (a 25 MHz board at 2 Mbaud:
# 12.5 cycles) is a phase accumulator: every cycle adds ``den``, and a bit boundary passes
# when the sum reaches ``num`` (num / den cycles per bit on average). Each boundary is then
# within one clock cycle of the ideal one and the error never accumulates over a frame.

@block
def uart_rx_fractional(clk, reset, rx, data, strobe, num: int, den: int):
    """:func:`uart_rx` at ``num / den`` clock cycles per bit (not a whole number)."""
    if num < 4 * den:
        raise ValueError(f"UART bit time {num}/{den}: at least 4 clock cycles per bit")
    sync = Signal(intbv(3)[2:])          # two flip-flops against metastability
    phase = Signal(intbv(0, min=0, max=num + den))
    bit = Signal(intbv(0, min=0, max=10))
    shift = Signal(intbv(0)[8:])
    busy = Signal(bool(0))
    centre = num - num // 2              # the start bit's centre comes half a bit on
    rest = num - den

    @always(clk.posedge)
    def receive():
        sync.next = concat(sync[0], rx)
        strobe.next = 0
        if reset:
            busy.next = 0
            phase.next = 0
            bit.next = 0
        elif not busy:
            if not sync[1]:              # a falling edge: the start bit's first cycle
                busy.next = 1
                phase.next = centre
                bit.next = 0
        elif phase < rest:
            phase.next = phase + den
        else:                            # a bit's centre
            phase.next = phase - rest
            if bit == 0:
                if sync[1]:              # not low at its centre: a glitch
                    busy.next = 0
                else:
                    bit.next = 1
            elif bit < 9:
                shift.next = concat(sync[1], shift[8:1])
                bit.next = bit + 1
            else:                        # the stop bit's centre
                busy.next = 0
                if sync[1]:
                    data.next = shift
                    strobe.next = 1

    return receive


@block
def uart_tx_fractional(clk, reset, tx, data, send, busy, num: int, den: int):
    """:func:`uart_tx` at ``num / den`` clock cycles per bit (not a whole number)."""
    phase = Signal(intbv(0, min=0, max=num + den))
    bit = Signal(intbv(0, min=0, max=10))
    shift = Signal(intbv(0x3FF)[10:])  # stop bit, 8 data bits (LSB first), start bit
    rest = num - den
    # the k-th boundary then falls ceil(k num / den - start_phase / den) cycles after the
    # start bit's: the nearest cycle to the ideal time (within half a cycle)
    start_phase = den // 2

    @always(clk.posedge)
    def transmit():
        if reset:
            busy.next = 0
            tx.next = 1
        elif not busy:
            tx.next = 1
            if send:
                shift.next = concat(True, data, False)
                busy.next = 1
                phase.next = start_phase
                bit.next = 0
                tx.next = 0
        elif phase < rest:
            phase.next = phase + den
        else:                            # a bit boundary
            phase.next = phase - rest
            if bit == 9:
                busy.next = 0
                tx.next = 1
            else:
                bit.next = bit + 1
                tx.next = shift[1]
                shift.next = shift >> 1

    return transmit
