"""The board's register map and frame format, written once as data.

Three things are generated from :func:`register_map` and the constants here:

- the RTL decoder of the board top (:mod:`hdl_gen.rtl.board_top`): which word address writes
  which input or gain register, and which register a read returns;
- the host's constants (:mod:`hdl_gen.host.hil` reads this module: addresses, commands,
  sync bytes, the CRC);
- the documentation page (:func:`markdown`, written to ``docs/fpga-registers.md``;
  a test checks the committed page is current).

Frames (every field one byte unless noted)::

    request  SYNC_REQUEST  cmd  seq  addr  count  data (3 bytes per word, count words)  crc
    reply    SYNC_REPLY    cmd  seq  addr  count  data (3 bytes per word, count words)  crc

A word is a 24-bit two's-complement value, most significant byte first; the board
keeps the register's low bits (its width is in the map) and sign-extends on reads.
``crc`` is CRC-8 (polynomial x^8 + x^2 + x + 1, 0x07, initial value 0, no
reflection) over every byte from ``cmd`` to the last data byte.

Commands: ``WRITE`` writes ``count`` words from ``addr`` and replies with no data;
``READ`` replies with ``count`` words from ``addr``; ``SAMPLE`` writes like ``WRITE``,
runs one control sample and replies with the output block (``OUTPUT_BLOCK``). A
``SAMPLE`` whose ``seq`` equals the last one run is not run again: the board replies
with the same outputs, so a host that retries after a lost reply never runs a period
twice. A request with a bad CRC gets the reply command ``ERR_CRC``; an unknown command
or an address or count outside the map, ``ERR_FRAME``; a request that stops
mid-frame for ``IDLE_BYTES`` byte times is dropped (and counted).
"""

from __future__ import annotations

from dataclasses import dataclass

from hdl_gen.design.fixed import FixedSpec

SYNC_REQUEST = 0xA5
SYNC_REPLY = 0x5A
WRITE, READ, SAMPLE = 0x01, 0x02, 0x03
ERR_CRC, ERR_FRAME = 0xE1, 0xE2
COMMANDS = {"WRITE": WRITE, "READ": READ, "SAMPLE": SAMPLE}
ERRORS = {"ERR_CRC": ERR_CRC, "ERR_FRAME": ERR_FRAME}
CRC_POLY = 0x07
WORD_BYTES = 3
HEADER_BYTES = 5          # sync, cmd, seq, addr, count
MAX_WORDS = 16            # words in one frame, at least (a layout's max_words)
IDLE_BYTES = 8            # a frame silent for this many byte times is dropped

# The map's blocks for n joints (:func:`layout`): the inputs from INPUT_BASE, input k of
# joint j at n * k + j; the outputs (tau_0 .. tau_{n-1}, status, id, design) from the next
# multiple of BLOCK_ALIGN; the gains from the next multiple of their span, gain g of joint
# j at stride * g + j (the core's gain_addr). For 3 joints: inputs 0x00, outputs 0x20,
# gains 0x40 with a stride of 4 (OUTPUT_BASE and GAIN_BASE below, the least they can be).
INPUT_BASE = 0x00
BLOCK_ALIGN = 0x20
OUTPUT_BASE = 0x20        # the 3-joint map's (and, up to 6 joints, every map's)
GAIN_BASE = 0x40          # the 3-joint map's (and, up to 6 joints, every map's)
ADDRESS_SPACE = 0x100     # the frame's addr byte
IDENT = 0x50C7A1          # what the id register reads: "this is a pumactl board top"

STATUS_FIELDS = (  # (name, low bit, bits, meaning), in the status word
    ("samples", 0, 8, "control samples run, modulo 256"),
    ("frame_errors", 8, 8, "requests with a bad CRC, unknown command or address, or "
                           "dropped mid-frame, modulo 256"),
    ("tau_saturations", 16, 8, "samples with a torque at its format's bound, modulo 256"),
)


@dataclass(frozen=True)
class Layout:
    """Where a design's blocks sit in the map (see the constants above)."""

    joints: int
    output_base: int
    gain_base: int
    gain_stride: int      # gain addresses per gain: the joints' next power of two, >= 4
    gain_span: int        # the core's gain_addr range (a power of two, at least 32)
    max_words: int        # words in one frame: the staging buffer's depth
    output_block: tuple[str, ...]   # what a SAMPLE replies, in order

    def gain_address(self, gain_index: int, joint: int) -> int:
        return self.gain_base + self.gain_stride * gain_index + joint


def gain_stride(joints: int) -> int:
    """Gain addresses per gain: the joint count's next power of two, at least 4 (gain g
    of joint j is at ``stride * g + j``; 3 joints keep the stride of 4 they were built
    with)."""
    return max(4, 1 << (joints - 1).bit_length())


def gain_address_bound(spec: FixedSpec) -> int:
    """The exclusive bound of ``gain_addr``: the gains' span, a power of two, at least 32."""
    span = gain_stride(spec.joints) * len(spec.law.gains)
    return max(32, 1 << (span - 1).bit_length())


def _align(x: int, to: int) -> int:
    return -(-x // to) * to


def layout(spec: FixedSpec) -> Layout:
    """The map's blocks for the spec's joints and law.

    Raises
    ------
    ValueError
        The joints' registers do not fit the frame's one-byte address.
    """
    n = spec.joints
    output_base = max(OUTPUT_BASE, _align(INPUT_BASE + n * len(spec.law.inputs), BLOCK_ALIGN))
    span = gain_address_bound(spec)
    gain_base = max(GAIN_BASE, _align(output_base + n + 3, max(BLOCK_ALIGN, span)))
    if gain_base + span > ADDRESS_SPACE:
        raise ValueError(f"{n} joints need gain addresses up to 0x{gain_base + span - 1:X}; "
                         f"the frame's address is one byte (up to 0x{ADDRESS_SPACE - 1:X})")
    block = tuple(f"tau_{j}" for j in range(n)) + ("status",)
    return Layout(n, output_base, gain_base, gain_stride(n), span,
                  max(MAX_WORDS, n * len(spec.law.inputs), len(block)), block)


# The link's baud rates: the FT231X (the ULX3S's USB UART) makes 3 MHz / n and, as its two
# special divisors, 2 and 3 Mbaud, its highest (FTDI AN232B-05, "Configuring FT232R,
# FT2232 and FT232B Baud Rates", section 2). A design's frames take the lowest of these at
# which one period's SAMPLE and its reply fill at most FRAME_SHARE of the control period
# (the rest: the host's turnaround and the sample's latency).
LINK_BAUDS = (1_000_000, 2_000_000, 3_000_000)
FRAME_SHARE = 0.8
BITS_PER_BYTE = 10        # 8N1: a start bit, 8 data bits, a stop bit


def period_bytes(spec: FixedSpec) -> tuple[int, int]:
    """(request, reply) bytes of one control period: the SAMPLE with every input, and
    its reply with the output block."""
    lay = layout(spec)
    request = HEADER_BYTES + WORD_BYTES * len(spec.law.inputs) * lay.joints + 1
    reply = HEADER_BYTES + WORD_BYTES * len(lay.output_block) + 1
    return request, reply


def frame_seconds(spec: FixedSpec, baud: int) -> float:
    """Seconds one period's request and reply take on the wire at ``baud``."""
    return BITS_PER_BYTE * sum(period_bytes(spec)) / baud


def link_baud(spec: FixedSpec, least: int = LINK_BAUDS[0]) -> int:
    """The lowest rate of :data:`LINK_BAUDS` (at least ``least``) at which a period's
    frames fit :data:`FRAME_SHARE` of the control period.

    Raises
    ------
    ValueError
        Not even the highest fits.
    """
    budget = FRAME_SHARE / spec.rate
    for baud in LINK_BAUDS:
        if baud >= least and frame_seconds(spec, baud) <= budget:
            return baud
    top = LINK_BAUDS[-1]
    raise ValueError(f"one period's frames ({sum(period_bytes(spec))} bytes) take "
                     f"{1e3 * frame_seconds(spec, top):.2f} ms at {top} baud, more than "
                     f"{100 * FRAME_SHARE:.0f} % of the {1e3 / spec.rate:g} ms control period")


@dataclass(frozen=True)
class Register:
    """One word of the map: ``access`` is "w" (host writes) or "r" (host reads)."""

    name: str
    address: int
    access: str
    width: int
    fmt: str | None  # the fixed-point format's name in FixedSpec.formats, if a value
    doc: str


def register_map(spec: FixedSpec, gains: str = "runtime") -> list[Register]:
    """Every register of the board top, in address order.

    Parameters
    ----------
    spec : FixedSpec
        The design's formats (register widths and scalings).
    gains : {"runtime", "constant"}
        Constant gains have no gain registers.
    """
    regs = []
    lay = layout(spec)
    n = lay.joints
    for k, name in enumerate(spec.law.inputs):
        fmt = spec.law.input_formats[name]
        for j in range(n):
            regs.append(Register(f"{name}_{j}", INPUT_BASE + n * k + j, "w",
                                 spec.formats[fmt].width, fmt,
                                 f"input {name} of joint {j} (format {fmt})"))
    tau = spec.formats["tau"]
    out = lay.output_base
    for j in range(n):
        regs.append(Register(f"tau_{j}", out + j, "r", tau.width, "tau",
                             f"torque of joint {j} from the last sample (format tau)"))
    regs.append(Register("status", out + n, "r", 24, None,
                         "; ".join(f"bits {lo}..{lo + bits - 1}: {doc}"
                                   for _, lo, bits, doc in STATUS_FIELDS)))
    regs.append(Register("id", out + n + 1, "r", 24, None, f"reads 0x{IDENT:06X}"))
    regs.append(Register("design", out + n + 2, "r", 24, None,
                         "the design identity: 24 bits of the SHA-256 of the formats, "
                         "gains, constants, fuzzy partitions and hdl options the bitstream "
                         "was built from (design_id)"))
    if gains == "runtime":
        for gi, (name, doc) in enumerate(spec.law.gains.items()):
            for j in range(n):
                regs.append(Register(f"{name}_{j}", lay.gain_address(gi, j), "w",
                                     spec.gain_formats[name].width, None,
                                     f"gain {doc}, joint {j} (format "
                                     f"{spec.gain_formats[name].describe()}); lands "
                                     "between samples"))
    return regs


OUTPUT_BLOCK = ("tau_0", "tau_1", "tau_2", "status")  # the 3-joint layout's output_block
IDENTITY_BLOCK = ("status", "id", "design")  # what the host reads first, from status on

# hdl options that shape the board's physical build, not the numbers it computes or the
# frames it speaks: a design routed at another clock or for another part is the same design
_NOT_IDENTITY = ("route", "device")


def design_id(spec: FixedSpec) -> int:
    """The design's identity, 24 bits: what the board top's ``design`` register reads.

    A SHA-256 over everything that decides the torques the board computes and the frames
    it speaks: every signal's and gain's format, the gains' codes (and whether they are
    registers), the constants and fuzzy partitions, the estimators, the velocity mode,
    the rate, and the ``hdl`` options (word lengths, architecture, pipeline, rounding,
    ranges). Two configs that differ in any of those differ here (but for a collision,
    about one in 16 million); the host compares it with its own before the first sample.
    """
    import hashlib
    import json

    from pumactl.spec.schema import to_plain

    hdl = {k: v for k, v in to_plain(spec.hdl).items() if k not in _NOT_IDENTITY}
    regs = [(r.name, r.address, r.access, r.width) for r in
            register_map_for_identity(spec, hdl.get("gains", "runtime"))]
    text = json.dumps({"datapath": spec.describe(), "hdl": hdl, "map": regs}, sort_keys=True,
                      default=str)
    return int(hashlib.sha256(text.encode()).hexdigest()[:6], 16)


def register_map_for_identity(spec: FixedSpec, gains: str) -> list[Register]:
    """The map without the identity register itself (its value is what is hashed)."""
    return [r for r in register_map(spec, gains) if r.name != "design"]


def crc8(data: bytes) -> int:
    """CRC-8 of ``data`` (polynomial 0x07, initial value 0, no reflection)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def frame(sync: int, cmd: int, seq: int, addr: int, words: list[int] = (),
          count: int | None = None) -> bytes:
    """One frame as bytes; ``count`` defaults to ``len(words)`` (a READ sends none)."""
    body = bytes([cmd, seq & 0xFF, addr, len(words) if count is None else count])
    for w in words:
        body += (w & 0xFFFFFF).to_bytes(WORD_BYTES, "big")
    return bytes([sync]) + body + bytes([crc8(body)])


def word_value(three: bytes) -> int:
    """A 24-bit two's-complement word as a Python int."""
    v = int.from_bytes(three, "big")
    return v - (1 << 24) if v & 0x800000 else v


def status_fields(word: int) -> dict[str, int]:
    """The status word's fields by name."""
    return {name: (word >> lo) & ((1 << n) - 1) for name, lo, n, _ in STATUS_FIELDS}


def markdown(spec: FixedSpec, gains: str = "runtime") -> str:
    """The documentation page of the map and the frame format (``docs/fpga-registers.md``)."""
    lay = layout(spec)
    lines = ["# Board register map and frame format", "",
             "Generated by `python -m hdl_gen.design.regmap` from",
             "`hdl_gen/design/regmap.py` for the default design (`configs/fpga.yaml`); the",
             "board top's decoder and the host code read the same data. Do not edit by hand.",
             "",
             "## Frames", "",
             "| field | bytes | request | reply |", "|---|---|---|---|",
             f"| sync | 1 | 0x{SYNC_REQUEST:02X} | 0x{SYNC_REPLY:02X} |",
             "| cmd | 1 | " + ", ".join(f"{k} 0x{v:02X}" for k, v in COMMANDS.items())
             + " | the request's cmd, or " + ", ".join(f"{k} 0x{v:02X}"
                                                      for k, v in ERRORS.items()) + " |",
             "| seq | 1 | the host's sequence number | the request's |",
             "| addr | 1 | first word address | the first address replied |",
             f"| count | 1 | words (at most {lay.max_words}) | words replied |",
             f"| data | {WORD_BYTES} x count | WRITE and SAMPLE: the words | READ and "
             "SAMPLE: the words |",
             "| crc | 1 | CRC-8 over cmd .. last data byte | the same |", "",
             "Words are 24-bit two's complement, most significant byte first. CRC-8:",
             f"polynomial 0x{CRC_POLY:02X}, initial value 0, no reflection.",
             "A `SAMPLE` replies with " + ", ".join(lay.output_block)
             + f" (addr 0x{lay.output_base:02X});",
             "a retried `SAMPLE` (same seq as the last one run) is answered without running",
             f"again. A request silent mid-frame for {IDLE_BYTES} byte times is dropped.", "",
             "## Registers", "",
             "| address | name | access | bits | meaning |", "|---|---|---|---|---|"]
    for r in register_map(spec, gains):
        lines.append(f"| 0x{r.address:02X} | {r.name} | {r.access} | {r.width} | {r.doc} |")
    lines += ["", "With `hdl.gains: constant` there are no gain registers.", ""]
    return "\n".join(lines)


def main() -> None:
    """Write the page for the default design to stdout."""
    from hdl_gen.design.fixed import from_scenario
    from pumactl import spec as spec_mod
    from pumactl.spec import shipped

    scenario = spec_mod.load(shipped.path("fpga.yaml"), [])
    print(markdown(from_scenario(scenario), scenario.hdl.gains), end="")


if __name__ == "__main__":
    main()
