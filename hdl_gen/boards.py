"""FPGA boards as data: the part, the clock, and the pins the board top uses.

A second board is a new :class:`Board` entry in :data:`BOARDS`; nothing else changes.
:func:`lpf` writes the entry as a Lattice constraint file (LPF) for nextpnr-ecp5.
"""

from __future__ import annotations

from dataclasses import dataclass

from pumactl.spec import PumactlError


@dataclass(frozen=True)
class Board:
    """One board: its ECP5 part (nextpnr's arguments), clock and pin sites."""

    name: str
    title: str
    part: str                      # the full part name, for the report
    pnr_args: tuple[str, ...]      # nextpnr-ecp5's device, package and speed arguments
    clock_mhz: float               # the board's oscillator
    baud: int                      # UART baud rate (clock / baud must be an integer)
    sites: dict[str, str]          # board-top port (or port[bit]) -> ball
    button_active_low: bool
    loader_board: str              # openFPGALoader -b NAME
    source: str                    # where the pin sites come from

    @property
    def divisor(self) -> int:
        """Clock cycles per UART bit."""
        return round(self.clock_mhz * 1e6 / self.baud)

    @property
    def baud_error(self) -> float:
        """Relative error of the achieved baud rate."""
        return abs(self.clock_mhz * 1e6 / self.divisor - self.baud) / self.baud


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
}


def board(name: str) -> Board:
    """The entry called ``name`` (raises a one-line error naming the known boards)."""
    try:
        return BOARDS[name]
    except KeyError:
        raise PumactlError(f"--board {name!r}: not a known board; known: "
                           f"{', '.join(sorted(BOARDS))}") from None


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
