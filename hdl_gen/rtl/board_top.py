"""The board top: the exported controller behind a UART, a frame decoder and LEDs,
composed of parts (:func:`reset_controller`, :func:`register_file`,
:func:`frame_engine`, :func:`status_leds`) in a short :func:`board_top`.

:func:`board_top` wraps :func:`hdl_gen.rtl.top.controller_block` (the same MyHDL source, so
the integer model still describes every bit of the torques) with

- a UART (:mod:`hdl_gen.rtl.uart`) at ``clock_hz / divisor`` baud, 8N1;
- the frame decoder of :mod:`hdl_gen.design.regmap`: requests are received into a staging
  buffer and checked (CRC, command, addresses) before any register is written, so a
  corrupted frame changes nothing; then the words are written one per cycle, a
  ``SAMPLE`` pulses ``start`` and waits for ``valid``, and the reply is sent;
- a power-on reset and a reset button (synchronised);
- LEDs: 0 a heartbeat (alive), 1 a sample was run in the last 2**(heartbeat - 6)
  cycles, 2 a frame error since reset, 3 the core is ready.

The register decoder is generated from :func:`hdl_gen.design.regmap.register_map`: one
write-enable comparator per writable register, and the readable registers OR-ed
onto the read word through per-register address matches.
"""

from __future__ import annotations

import math
from fractions import Fraction

from myhdl import Signal, always, always_comb, block, concat, enum, intbv

from hdl_gen.design import regmap as rm
from hdl_gen.design.fixed import FixedSpec
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.rtl.top import port_order, ports
from hdl_gen.rtl.uart import uart_rx, uart_rx_fractional, uart_tx, uart_tx_fractional

LEDS = 4
BOARD_ENTITY = "pumactl_board"
WORD = 8 * rm.WORD_BYTES


@block
def write_decoder(clk, wr_en, wr_addr, wr_data, reg, address: int):
    """``reg`` (a core input) takes the low bits of the word written to ``address``."""
    width = len(reg)

    @always(clk.posedge)
    def write():
        if wr_en and wr_addr == address:
            reg.next = wr_data[width:].signed()

    return write


@block
def read_driver(rd_addr, out, value, address: int, signed_value: bool):
    """``out`` is ``value`` sign-extended to a word when ``rd_addr`` is ``address``, else 0
    (the drivers of all readable registers are OR-ed into the read word)."""
    if isinstance(value, int):
        code = value & ((1 << WORD) - 1)

        @always_comb
        def drive_const():
            if rd_addr == address:
                out.next = code
            else:
                out.next = 0

        return drive_const
    width = len(value)
    if width == WORD:
        @always_comb
        def drive_word():
            if rd_addr == address:
                out.next = value
            else:
                out.next = 0

        return drive_word

    @always_comb
    def drive():
        if rd_addr == address:
            if signed_value and value[width - 1]:
                out.next = concat(intbv(-1)[WORD - width:], value[width:])
            else:
                out.next = concat(intbv(0)[WORD - width:], value[width:])
        else:
            out.next = 0

    return drive


@block
def word_or(a, b, y):
    @always_comb
    def either():
        y.next = a | b

    return either


@block
def crc_step(crc, byte, out):
    """``out`` = the CRC-8 (:func:`hdl_gen.design.regmap.crc8`) of ``byte`` after ``crc``."""
    poly = rm.CRC_POLY

    @always_comb
    def step():
        c = intbv(0)[8:]
        c[:] = crc ^ byte
        for bit in range(8):  # noqa: B007  (VHDL: no name may start with "_")
            if c[7]:
                c[:] = concat(c[7:0], intbv(0)[1:]) ^ poly
            else:
                c[:] = concat(c[7:0], intbv(0)[1:])
        out.next = c

    return step


def _spans(regs: list[rm.Register], access: str) -> list[tuple[int, int]]:
    """(first, end) address runs of the registers with ``access``."""
    runs: list[tuple[int, int]] = []
    for r in sorted((r for r in regs if r.access == access), key=lambda r: r.address):
        if runs and runs[-1][1] == r.address:
            runs[-1] = (runs[-1][0], r.address + 1)
        else:
            runs.append((r.address, r.address + 1))
    return runs


@block
def reset_controller(clk, button, reset, button_active_low: bool):
    """``reset`` from a power-on counter (FPGA configuration starts it at 0) and the
    button, synchronised over two flip-flops."""
    por = Signal(intbv(0, min=0, max=16))
    button_sync = Signal(intbv(0)[2:])
    pressed_level = 0 if button_active_low else 1
    pressed = Signal(bool(0))

    @always_comb
    def press():
        pressed.next = button == pressed_level

    @always(clk.posedge)
    def resets():
        button_sync.next = concat(button_sync[0], pressed)
        if por != 15:
            por.next = por + 1
        reset.next = por != 15 or button_sync[1]

    return press, resets


@block
def register_file(clk, core: dict, regs: list, gains_mode: str, wr_en, wr_addr, wr_data,
                  rd_addr, rd_word, status, spec: FixedSpec):
    """The register map's decoder (:func:`hdl_gen.design.regmap.register_map`): a write
    comparator per writable core input, the readable registers OR-ed onto ``rd_word``
    through per-register address matches, and the core's gain port."""
    insts = []
    lay = rm.layout(spec)
    readable = {name: (core[name], True) for name in lay.output_block if name in core}
    readable.update(status=(status, False), id=(rm.IDENT, False),
                    design=(rm.design_id(spec), False))
    drivers = []
    for r in regs:
        if r.access == "w" and r.name in core:        # an input of the core
            insts.append(write_decoder(clk, wr_en, wr_addr, wr_data, core[r.name], r.address))
        elif r.access == "r":
            out = Signal(intbv(0)[WORD:])
            value, signed_value = readable[r.name]
            insts.append(read_driver(rd_addr, out, value, r.address, signed_value))
            drivers.append(out)
    while len(drivers) > 1:   # OR the drivers: a tree of two-input ORs, into rd_word
        pairs, drivers = drivers, []
        for k in range(0, len(pairs) - 1, 2):
            y = rd_word if len(pairs) == 2 else Signal(intbv(0)[WORD:])
            insts.append(word_or(pairs[k], pairs[k + 1], y))
            drivers.append(y)
        if len(pairs) % 2:
            drivers.append(pairs[-1])
    if drivers[0] is not rd_word:
        raise ValueError("the read word needs at least two readable registers")
    gain_we, gain_addr, gain_data = core["gain_we"], core["gain_addr"], core["gain_data"]
    gain_width = len(gain_data)
    gain_base = lay.gain_base
    gain_end = gain_base + lay.gain_span if gains_mode == "runtime" else gain_base
    addr_bits = lay.gain_span.bit_length() - 1  # the base is a multiple of the span

    @always_comb
    def gain_port():  # a word written at the gain base + k is the core's gain k
        gain_we.next = wr_en and wr_addr >= gain_base and wr_addr < gain_end
        gain_addr.next = wr_addr[addr_bits:]
        gain_data.next = wr_data[gain_width:].signed()

    insts.append(gain_port)
    return insts


@block
def frame_engine(clk, reset, rx_data, rx_strobe, tx_data, tx_send, tx_busy, wr_en,
                 wr_addr, wr_data, rd_addr, rd_word, status, start, ready, valid, at_bound,
                 error_seen, regs: list, spec: FixedSpec, gains_mode: str, divisor):
    """The frame decoder and reply sequencer: a request is received into a staging
    buffer and checked (CRC, command, addresses) before any register is written; then
    the words are written one per cycle, a ``SAMPLE`` pulses ``start`` and waits for
    ``valid``, and the reply is sent. ``status`` counts samples, frame errors and
    saturated samples (``at_bound``: a torque at its format's bound); ``error_seen`` holds
    a frame error since reset."""
    lay = rm.layout(spec)
    n_inputs = sum(1 for r in regs if r.access == "w" and r.address < lay.output_base)
    input_end = rm.INPUT_BASE + n_inputs
    gain_base = lay.gain_base
    gain_limit = gain_base + (lay.gain_stride * len(spec.law.gains) if gains_mode == "runtime"
                              else 0)
    max_words = lay.max_words
    (r0_lo, r0_hi), = _spans(regs, "r")
    n_out = len(lay.output_block)
    if [r.name for r in regs if r.access == "r"][:n_out] != list(lay.output_block):
        raise ValueError("the output block must be the first readable registers")
    state_t = enum("ST_HUNT", "ST_HEADER", "ST_DATA", "ST_CHECK", "ST_COMMIT", "ST_START",
                   "ST_RUN", "ST_REPLY", "ST_SEND", "ST_HOLD", "ST_DRAIN")
    state = Signal(state_t.ST_HUNT)
    hdr_index = Signal(intbv(0, min=0, max=5))
    cmd, seq, addr, count = (Signal(intbv(0)[8:]) for _ in range(4))
    crc_rx, crc_rx_next = Signal(intbv(0)[8:]), Signal(intbv(0)[8:])
    crc_tx, crc_tx_next = Signal(intbv(0)[8:]), Signal(intbv(0)[8:])
    stage = [Signal(intbv(0)[WORD:]) for _ in range(max_words)]
    stage_out = Signal(intbv(0)[WORD:])
    word_index = Signal(intbv(0, min=0, max=max_words + 1))
    byte_index = Signal(intbv(0, min=0, max=rm.WORD_BYTES))
    acc = Signal(intbv(0)[16:])
    idle_limit = math.ceil(rm.IDLE_BYTES * 10 * divisor)
    idle = Signal(intbv(0, min=0, max=idle_limit + 1))
    last_seq, have_last = Signal(intbv(0)[8:]), Signal(bool(0))
    reply_cmd, reply_addr, reply_count = (Signal(intbv(0)[8:]) for _ in range(3))
    tx_pos = Signal(intbv(0, min=0, max=rm.HEADER_BYTES + 1))   # header bytes sent
    samples, frame_errors, saturations = (Signal(intbv(0)[8:]) for _ in range(3))

    @always_comb
    def staged_word():  # word_index reaches max_words after a frame of max_words words
        if word_index < max_words:
            stage_out.next = stage[word_index]
        else:
            stage_out.next = 0

    @always_comb
    def read_address():
        rd_addr.next = (reply_addr + word_index) & 0xFF

    @always_comb
    def status_word():
        status.next = concat(saturations, frame_errors, samples)

    @always(clk.posedge)
    def frames():
        tx_send.next = 0
        wr_en.next = 0
        start.next = 0
        if reset:
            state.next = state_t.ST_HUNT
            have_last.next = 0
            samples.next = 0
            frame_errors.next = 0
            saturations.next = 0
            error_seen.next = 0
            idle.next = 0
        else:
            if valid:
                samples.next = (samples + 1) & 0xFF
                if at_bound:
                    saturations.next = (saturations + 1) & 0xFF
            if state == state_t.ST_HUNT:
                if rx_strobe and rx_data == rm.SYNC_REQUEST:
                    state.next = state_t.ST_HEADER
                    hdr_index.next = 1
                    crc_rx.next = 0
                    idle.next = 0
            elif (state == state_t.ST_HEADER or state == state_t.ST_DATA
                  or state == state_t.ST_CHECK):
                if rx_strobe:
                    idle.next = 0
                    crc_rx.next = crc_rx_next
                    if state == state_t.ST_HEADER:
                        if hdr_index == 1:
                            cmd.next = rx_data
                        elif hdr_index == 2:
                            seq.next = rx_data
                        elif hdr_index == 3:
                            addr.next = rx_data
                        else:
                            count.next = rx_data
                        if hdr_index == 4:
                            word_index.next = 0
                            byte_index.next = 0
                            if rx_data > max_words:   # no frame this long: hunt again
                                frame_errors.next = (frame_errors + 1) & 0xFF
                                error_seen.next = 1
                                reply_cmd.next = rm.ERR_FRAME
                                reply_count.next = 0
                                reply_addr.next = 0
                                state.next = state_t.ST_REPLY
                            elif (cmd == rm.READ or rx_data == 0):
                                state.next = state_t.ST_CHECK
                            else:
                                state.next = state_t.ST_DATA
                        else:
                            hdr_index.next = hdr_index + 1
                    elif state == state_t.ST_DATA:
                        if byte_index == rm.WORD_BYTES - 1:
                            stage[word_index].next = concat(acc, rx_data)
                            byte_index.next = 0
                            word_index.next = word_index + 1
                            if word_index + 1 == count:
                                state.next = state_t.ST_CHECK
                        else:
                            acc.next = concat(acc[8:0], rx_data)
                            byte_index.next = byte_index + 1
                    else:   # CHECK: the CRC byte
                        word_index.next = 0
                        reply_count.next = 0
                        reply_addr.next = addr
                        reply_cmd.next = cmd
                        valid_write = (addr + count <= input_end
                                       or (addr >= gain_base and addr + count <= gain_limit)
                                       or count == 0)
                        valid_read = addr >= r0_lo and addr + count <= r0_hi
                        if rx_data != crc_rx:
                            reply_cmd.next = rm.ERR_CRC
                            reply_addr.next = 0
                            frame_errors.next = (frame_errors + 1) & 0xFF
                            error_seen.next = 1
                            state.next = state_t.ST_REPLY
                        elif cmd == rm.READ and valid_read:
                            reply_count.next = count
                            state.next = state_t.ST_REPLY
                        elif cmd == rm.SAMPLE and valid_write and have_last \
                                and seq == last_seq:
                            # a retry of the sample already run: its outputs again
                            reply_addr.next = r0_lo
                            reply_count.next = n_out
                            state.next = state_t.ST_REPLY
                        elif (cmd == rm.WRITE or cmd == rm.SAMPLE) and valid_write:
                            state.next = state_t.ST_COMMIT
                        else:
                            reply_cmd.next = rm.ERR_FRAME
                            reply_addr.next = 0
                            frame_errors.next = (frame_errors + 1) & 0xFF
                            error_seen.next = 1
                            state.next = state_t.ST_REPLY
                elif idle == idle_limit:   # silent mid-frame: drop it
                    frame_errors.next = (frame_errors + 1) & 0xFF
                    error_seen.next = 1
                    state.next = state_t.ST_HUNT
                else:
                    idle.next = idle + 1
            elif state == state_t.ST_COMMIT:
                if word_index == count:
                    word_index.next = 0
                    if cmd == rm.SAMPLE:
                        state.next = state_t.ST_START
                    else:
                        state.next = state_t.ST_REPLY
                else:
                    wr_en.next = 1
                    wr_addr.next = (addr + word_index) & 0xFF
                    wr_data.next = stage_out
                    word_index.next = word_index + 1
            elif state == state_t.ST_START:
                if ready:
                    start.next = 1
                    state.next = state_t.ST_RUN
            elif state == state_t.ST_RUN:
                if valid:
                    last_seq.next = seq
                    have_last.next = 1
                    reply_addr.next = r0_lo
                    reply_count.next = n_out
                    state.next = state_t.ST_REPLY
            elif state == state_t.ST_REPLY:   # start the reply: header bytes, then words
                tx_pos.next = 0
                word_index.next = 0
                byte_index.next = 0
                crc_tx.next = 0
                state.next = state_t.ST_SEND
            elif state == state_t.ST_SEND:
                if not tx_busy:
                    tx_send.next = 1
                    state.next = state_t.ST_HOLD
                    if tx_pos == 0:
                        tx_data.next = rm.SYNC_REPLY
                    elif tx_pos == 1:
                        tx_data.next = reply_cmd
                    elif tx_pos == 2:
                        tx_data.next = seq
                    elif tx_pos == 3:
                        tx_data.next = reply_addr
                    elif tx_pos == 4:
                        tx_data.next = reply_count
                    elif word_index < reply_count:
                        if byte_index == 0:
                            tx_data.next = rd_word[24:16]
                        elif byte_index == 1:
                            tx_data.next = rd_word[16:8]
                        else:
                            tx_data.next = rd_word[8:0]
                    else:
                        tx_data.next = crc_tx
            elif state == state_t.ST_HOLD:    # one cycle for tx_busy to rise
                if tx_pos >= 1 and not (tx_pos == rm.HEADER_BYTES
                                        and word_index == reply_count):
                    crc_tx.next = crc_tx_next
                state.next = state_t.ST_DRAIN
                if tx_pos < rm.HEADER_BYTES:
                    tx_pos.next = tx_pos + 1
                elif word_index == reply_count:
                    state.next = state_t.ST_HUNT   # the CRC byte is on its way
                elif byte_index == rm.WORD_BYTES - 1:
                    byte_index.next = 0
                    word_index.next = word_index + 1
                else:
                    byte_index.next = byte_index + 1
            else:   # DRAIN: wait for the byte to leave
                if not tx_busy:
                    state.next = state_t.ST_SEND

    return (crc_step(crc_rx, rx_data, crc_rx_next), crc_step(crc_tx, tx_data, crc_tx_next),
            staged_word, read_address, status_word, frames)


@block
def bound_hit(tau, hit, lo: int, hi: int):
    """hit = tau at a bound of its format (lo or hi)."""
    @always_comb
    def compare():
        hit.next = tau == lo or tau == hi

    return compare


@block
def either_of(a, b, y):
    @always_comb
    def either():
        y.next = a or b

    return either


@block
def status_leds(clk, led, ready, valid, error_seen, heartbeat_bits: int,
                led_active_low: bool):
    """LEDs: 0 a heartbeat (alive), 1 a sample was run in the last 2**(heartbeat - 6)
    cycles, 2 a frame error since reset, 3 the core is ready."""
    beat_top = (1 << heartbeat_bits) - 1
    beat = Signal(intbv(0)[heartbeat_bits:])
    recent_top = (1 << max(heartbeat_bits - 6, 1)) - 1
    recent = Signal(intbv(0, min=0, max=recent_top + 1))
    active, alive = Signal(bool(0)), Signal(bool(0))
    lit = Signal(intbv(0)[LEDS:])

    @always(clk.posedge)
    def lights():
        if beat == beat_top:
            beat.next = 0
        else:
            beat.next = beat + 1
        alive.next = beat[heartbeat_bits - 1]
        if valid:
            recent.next = recent_top
            active.next = 1
        elif recent != 0:
            recent.next = recent - 1
        else:
            active.next = 0
        lit.next = concat(ready, error_seen, active, alive)

    dark = (1 << LEDS) - 1 if led_active_low else 0  # a board whose LEDs light on 0

    @always_comb
    def leds():
        led.next = lit ^ dark

    return lights, leds


@block
def board_top(clk, button, uart_in, uart_out, led, spec: FixedSpec, divisor,
              button_active_low: bool = True, heartbeat_bits: int = 24,
              core_options: dict | None = None, report: dict | None = None,
              probes: dict | None = None, led_active_low: bool = False):
    """The board top (ports: ``clk``, ``button``, ``uart_in``, ``uart_out``, ``led``).

    Parameters
    ----------
    spec : FixedSpec
        The controller's formats (as :func:`hdl_gen.rtl.top.controller_block`).
    divisor : int or fractions.Fraction
        Clock cycles per UART bit (a fraction: the accumulator UART of
        :mod:`hdl_gen.rtl.uart`).
    button_active_low : bool
        The reset button's polarity.
    heartbeat_bits : int
        LED 0 toggles every 2**(heartbeat_bits - 1) cycles.
    core_options : dict
        architecture, pipeline, gains, multipliers of the core.
    report : dict, optional
        Receives the core's elaboration report.
    probes : dict, optional
        Receives the core's internal control signals (as :func:`hdl_gen.rtl.top.controller_block`).
    led_active_low : bool
        The LEDs light when their pin is low (the outputs are inverted).
    """
    options = dict(core_options or {})
    gains_mode = options.get("gains", "runtime")
    regs = rm.register_map(spec, gains_mode)
    core = ports(spec)
    core["clk"] = clk
    from hdl_gen.rtl import top

    reset = core["reset"]
    rx_data, rx_strobe = Signal(intbv(0)[8:]), Signal(bool(0))
    tx_data, tx_send, tx_busy = Signal(intbv(0)[8:]), Signal(bool(0)), Signal(bool(0))
    wr_en, wr_addr, wr_data = Signal(bool(0)), Signal(intbv(0)[8:]), Signal(intbv(0)[WORD:])
    rd_addr, rd_word = Signal(intbv(0)[8:]), Signal(intbv(0)[WORD:])
    status = Signal(intbv(0)[WORD:])
    error_seen = Signal(bool(0))
    start, ready, valid = core["start"], core["ready"], core["valid"]
    bit_time = Fraction(divisor)   # clock cycles per bit: whole, or the accumulator's
    if bit_time.denominator == 1:
        uart_units = (uart_rx(clk, reset, uart_in, rx_data, rx_strobe, divisor),
                      uart_tx(clk, reset, uart_out, tx_data, tx_send, tx_busy, divisor))
    else:
        num, den = bit_time.numerator, bit_time.denominator
        uart_units = (uart_rx_fractional(clk, reset, uart_in, rx_data, rx_strobe, num, den),
                      uart_tx_fractional(clk, reset, uart_out, tx_data, tx_send, tx_busy, num,
                                         den))
    # at_bound: any torque at its format's bound (the status word's saturation count)
    tau_fmt = spec.formats["tau"]
    bounds, at_bound = [], None
    for name in top.output_names(spec):
        hit = Signal(bool(0))
        bounds.append(bound_hit(core[name], hit, tau_fmt.lo_int, tau_fmt.hi_int))
        if at_bound is not None:
            either = Signal(bool(0))
            bounds.append(either_of(at_bound, hit, either))
            hit = either
        at_bound = hit
    return (top.controller_block(spec)(*[core[k] for k in port_order(spec)], spec=spec,
                                       report=report, probes=probes, **options),
            reset_controller(clk, button, reset, button_active_low),
            *uart_units,
            register_file(clk, core, regs, gains_mode, wr_en, wr_addr, wr_data, rd_addr,
                          rd_word, status, spec),
            frame_engine(clk, reset, rx_data, rx_strobe, tx_data, tx_send, tx_busy, wr_en,
                         wr_addr, wr_data, rd_addr, rd_word, status, start, ready, valid,
                         at_bound, error_seen, regs, spec, gains_mode, divisor),
            status_leds(clk, led, ready, valid, error_seen, heartbeat_bits, led_active_low),
            bounds)
