"""FPGA boards as data: the family, the part, the clock, and the pins the board top uses.

A new board is a new :class:`Board` entry in :data:`BOARDS`; a board of a family
already here needs nothing else. Two families: Lattice ECP5 (:func:`lpf` writes the
pins as an LPF for nextpnr-ecp5, ecppack packs the bitstream) and Gowin GW2A
(:func:`cst` writes a CST for nextpnr-himbaechel's Gowin arch, Apicula's gowin_pack
packs it); :data:`FAMILIES` holds each family's tools.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from pumactl.spec import PumactlError


@dataclass(frozen=True)
class Family:
    """An FPGA family's open flow: Yosys synthesis, nextpnr, the packer."""

    name: str
    synth: str                     # the Yosys command (synth_ecp5, synth_gowin)
    pnr_tool: str                  # the nextpnr of hdl_gen.toolchain.tools
    pack_tool: str                 # the packer of hdl_gen.toolchain.tools
    constraints: str               # the constraint file's suffix (lpf, cst)
    bitstream: str                 # the bitstream's suffix (bit, fs)
    resources: dict                # report key -> nextpnr's utilisation cell type
    # Whether nextpnr's timing model of the family times paths through the multipliers:
    # where it does not, no Fmax (and no "met") is claimed for a design that has them.
    # tests/test_gowin_timing.py holds each value to the truth on a test design.
    times_multipliers: bool = True


# What is said instead of an Fmax where a family's timing model misses the multipliers
UNTIMED_NOTE = ("routed and packed; nextpnr's {family} timing model does not cover the "
                "multipliers, so no Fmax and no timing closure are claimed")

FAMILIES: dict[str, Family] = {
    "ECP5": Family("ECP5", "synth_ecp5", "nextpnr-ecp5", "ecppack", "lpf", "bit",
                   {"LUTs": "TRELLIS_COMB", "registers": "TRELLIS_FF",
                    "multipliers (MULT18X18D)": "MULT18X18D", "block RAM (DP16KD)": "DP16KD",
                    "I/O": "TRELLIS_IO"}),
    "GW2A": Family("GW2A", "synth_gowin", "nextpnr-himbaechel", "gowin_pack", "cst", "fs",
                   {"LUTs": "LUT4", "registers": "DFF", "multipliers (MULT18X18)": "MULT18X18",
                    "block RAM (BSRAM)": "BSRAM", "I/O": "IOB"},
                   times_multipliers=False),
}


@dataclass(frozen=True)
class Board:
    """One board: its part (nextpnr's arguments), clock and pin sites."""

    name: str
    title: str
    part: str                      # the full part name, for the report
    pnr_args: tuple[str, ...]      # nextpnr's device (package, speed) arguments
    clock_mhz: float               # the board's oscillator
    baud: int                      # UART baud rate (clock / baud must be an integer)
    sites: dict[str, str]          # board-top port (or port[bit]) -> ball
    button_active_low: bool
    loader_board: str              # openFPGALoader -b NAME
    source: str                    # where the pin sites come from
    family: str = "ECP5"           # a key of FAMILIES
    led_active_low: bool = False
    io_types: dict[str, str] | None = None  # port -> I/O standard (default LVCMOS33)
    pack_args: tuple[str, ...] = ()         # the packer's device arguments

    @property
    def flow(self) -> Family:
        return FAMILIES[self.family]

    @property
    def divisor(self) -> int:
        """Clock cycles per UART bit at the board's own baud rate."""
        return round(self.clock_mhz * 1e6 / self.baud)

    @property
    def baud_error(self) -> float:
        """Relative error of the achieved baud rate."""
        return abs(self.clock_mhz * 1e6 / self.divisor - self.baud) / self.baud

    def divisor_at(self, baud: int) -> Fraction:
        """Clock cycles per bit at ``baud``, exact: a whole number is the plain UART, a
        fraction the accumulator UART (:mod:`hdl_gen.rtl.uart`), whose mean rate is exact."""
        return Fraction(round(self.clock_mhz * 1e6), baud)


BOARDS: dict[str, Board] = {
    "ulx3s-85f": Board(
        name="ulx3s-85f", title="Radiona ULX3S with the LFE5U-85F",
        part="LFE5U-85F-6BG381C", pnr_args=("--85k", "--package", "CABGA381", "--speed", "6"),
        clock_mhz=25.0, baud=1_000_000,
        sites={"clk": "G2", "uart_out": "L4", "uart_in": "M1", "button": "T1",
               "led[0]": "B2", "led[1]": "C2", "led[2]": "C1", "led[3]": "D2"},
        button_active_low=False, loader_board="ulx3s",
        source="the board's constraint file ulx3s_v20.lpf (github.com/emard/ulx3s, "
               "doc/constraints): clk_25mhz G2, ftdi_rxd L4 (the FPGA transmits), "
               "ftdi_txd M1 (the FPGA receives), led[0..3] B2 C2 C1 D2, the FIRE2 button "
               "T1 (active high)"),
    # The Gowin part has 48 MULT18X18 (the default design takes 8) and the same
    # 18 x 18 multiplier width; its packer and placer are another architecture's.
    "tang-primer-20k": Board(
        name="tang-primer-20k", title="Sipeed Tang Primer 20K on its Dock",
        part="GW2A-LV18PG256C8/I7",
        # T10 (the key) is a dual-purpose configuration pin, SSPI's SI (SI/D2 in
        # Apicula's pinout): freed as a user pin for the router and the packer, as the
        # board's LiteX platform does through Gowin's own flow (use_sspi_as_gpio)
        pnr_args=("--device", "GW2A-LV18PG256C8/I7", "--vopt", "family=GW2A-18",
                  "--vopt", "sspi_as_gpio"),
        clock_mhz=27.0, baud=1_000_000,  # 27 cycles a bit
        sites={"clk": "H11", "uart_out": "M11", "uart_in": "T13", "button": "T10",
               "led[0]": "L16", "led[1]": "L14", "led[2]": "N16", "led[3]": "N14"},
        button_active_low=True, loader_board="tangprimer20k", family="GW2A",
        led_active_low=True, pack_args=("-d", "GW2A-18", "--sspi_as_gpio"),
        io_types={"led[0]": "LVCMOS18", "led[1]": "LVCMOS18", "led[2]": "LVCMOS18",
                  "led[3]": "LVCMOS18"},
        source="litex-boards platforms/sipeed_tang_primer_20k.py (github.com/litex-hub/"
               "litex-boards): clk27 H11, serial rx T13 and tx M11 (the BL616's UART), "
               "user_led 0, 1, 3, 2 on the Dock at L16, L14, N16, N14 (LVCMOS18); Sipeed's "
               "Primer 20K example 'decode_led_on' (its wiki): the Dock's key S0 on T10, "
               "low when pressed, and LEDs lit by a low pin"),
}


def board(name: str) -> Board:
    """The entry called ``name`` (raises a one-line error naming the known boards)."""
    try:
        return BOARDS[name]
    except KeyError:
        raise PumactlError(f"--board {name!r}: not a known board; known: "
                           f"{', '.join(sorted(BOARDS))}") from None


def constraints(b: Board) -> str:
    """The board's constraint file, in its family's format."""
    return lpf(b) if b.flow.constraints == "lpf" else cst(b)


def cst(b: Board) -> str:
    """The CST (Gowin physical constraints) of board ``b`` for the board top's ports; the
    clock constraint goes to nextpnr as ``--freq``."""
    lines = [f"// {b.title}: pins of the pumactl board top ({b.source})"]
    for port, site in b.sites.items():
        io = (b.io_types or {}).get(port, "LVCMOS33")
        pull = "NONE" if port == "clk" else ("UP" if port != "button" or b.button_active_low
                                             else "DOWN")
        lines += [f'IO_LOC "{port}" {site};',
                  f'IO_PORT "{port}" IO_TYPE={io} PULL_MODE={pull};']
    return "\n".join(lines) + "\n"


def lpf(b: Board) -> str:
    """The LPF of board ``b`` for the board top's ports."""
    lines = [f"# {b.title}: pins of the pumactl board top ({b.source})"]
    for port, site in b.sites.items():
        lines.append(f'LOCATE COMP "{port}" SITE "{site}";')
        pull = "DOWN" if port == "button" and not b.button_active_low else "UP"
        extra = " DRIVE=4" if port.startswith("led") or port == "uart_out" else ""
        mode = "NONE" if port == "clk" else pull
        lines.append(f'IOBUF PORT "{port}" PULLMODE={mode} IO_TYPE=LVCMOS33{extra};')
    lines.append(f'FREQUENCY PORT "clk" {b.clock_mhz:g} MHZ;')
    return "\n".join(lines) + "\n"
