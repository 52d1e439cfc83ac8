"""``pumactl doctor``: every external tool and compile cache the commands use, found or not.

For each tool: where it was found (or why not), its version, its YoWASP cache state, and
what a missing one disables. For each cache: its folder and whether it can be written.
``prepare`` compiles what a first run would (the YoWASP tools, the simulation kernel),
each with its one line, so a machine can be made ready before it is needed (an image
build, a CI step, a laptop before a flight).

The rows are data (:func:`check`); the command only prints them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hdl_gen.toolchain import tools, yowasp

# What each tool does for the commands, and so what its absence disables
USES = {
    "yosys": "export-vhdl's synthesis, proofs and routes (or --no-synth), hdl-report, "
             "bitstreams",
    "nextpnr-ecp5": "the routed ECP5 figures of export-vhdl, the ULX3S bitstream",
    "ecppack": "the ULX3S bitstream (export-vhdl --board ulx3s-85f)",
    "nextpnr-himbaechel": "the Gowin route (export-vhdl --board tang-primer-20k)",
    "gowin_pack": "the Gowin bitstream (export-vhdl --board tang-primer-20k)",
    "ghdl": "export-vhdl's VHDL check against the vectors (or --no-check), the "
            "cosimulations",
    "iverilog": "export-vhdl's check of the Verilog (what is flashed) and of the routed "
                "netlist against the vectors",
}


@dataclass(frozen=True)
class Row:
    """One line of the report: a tool or a cache."""

    name: str
    ok: bool
    where: str    # the command or folder
    version: str  # a tool's version line, a cache's state
    note: str     # the cache state, or what is disabled without it


def _tool_row(name: str, prepare: bool) -> Row:
    located = tools.locate(name)
    if not located.found:
        return Row(name, False, "-", "-", f"{located.reason}; without it: "
                   f"{USES.get(name, 'the commands that run it')}")
    cache = yowasp.cache_of(located.command)
    if cache is not None and not cache.prepared and not prepare:
        return Row(name, True, located.command[0], "not prepared",
                   cache.state() + "; pumactl doctor --prepare does it now")
    found = tools.find(name)
    if not found.found:
        return Row(name, False, located.command[0], "-",
                   f"{found.reason}; without it: {USES.get(name, 'the commands that run it')}")
    state = cache.state() if cache is not None else "system build (no YoWASP cache)"
    return Row(name, True, found.command[0], _short_version(name, found.version), state)


def _short_version(name: str, text: str) -> str:
    """``text``'s version number (a tool's whole ``--version`` line is a paragraph)."""
    import re

    if name == "gowin_pack":  # prints its usage, not a version: Apicula's is the one
        from importlib import metadata

        try:
            return f"apycula {metadata.version('apycula')}"
        except metadata.PackageNotFoundError:
            return "-"
    m = re.search(r"\d+\.\d+(?:\.\d+)?(?:-\d+)?", text)
    return m.group(0) if m else (text[:30] or "-")


def _folder_row(name: str, folder: Path, what: str) -> Row:
    probe = folder
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    writable = probe.is_dir() and os.access(probe, os.W_OK | os.X_OK)
    state = "writable" if writable else "NOT writable: " + what
    return Row(name, writable, str(folder), "exists" if folder.exists() else "not made yet",
               state)


def check(prepare: bool = False, progress: Callable[[str], None] = print) -> list[Row]:
    """The report's rows; with ``prepare``, YoWASP tools not yet compiled are prepared
    (about a minute for Yosys) and the simulation kernel is compiled if it is not cached.
    """
    rows = [_tool_row(name, prepare) for name in tools.TOOLS]
    from pumactl.plant import codecache
    from pumactl.sim import kernel

    compiled = kernel.is_compiled_on_disk()
    if prepare and not compiled:
        progress("compiling the simulation kernel (once per install, about a minute)")
        _compile_kernel()
        compiled = kernel.is_compiled_on_disk()
    import numba

    rows.append(Row("numba kernel", True, f"numba {numba.__version__}",
                    "compiled and cached" if compiled else "not compiled yet",
                    "the first run compiles it (about a minute)" if not compiled else
                    "later runs load it in a fraction of a second"))
    rows.append(_folder_row("YoWASP cache", yowasp.cache_root(),
                            "YoWASP tools compile into a temporary folder on every command; "
                            f"set {yowasp.CACHE_ENV}"))
    rows.append(_folder_row("fixed-point code cache", codecache.cache_dir(),
                            "the fixed-point datapath compiles in memory on every run; "
                            f"set {codecache.ENV}"))
    return rows


def _compile_kernel() -> None:
    """One 0.01 s run of the default scenario: numba compiles and caches the kernel."""
    from pumactl import spec
    from pumactl.batch import runner
    from pumactl.spec import shipped

    scenario = spec.load(shipped.path("step_noise.yaml"), ["sim.duration=0.01"])
    runner.run_batch([scenario])


def render(rows: list[Row]) -> str:
    """The rows as an aligned text table."""
    head = ("", "tool or cache", "found at", "version / state", "")
    table = [head] + [("ok" if r.ok else "--", r.name, r.where, r.version, r.note)
                      for r in rows]
    widths = [max(len(row[k]) for row in table) for k in range(4)]
    return "\n".join("  ".join(cell.ljust(widths[k]) if k < 4 else cell
                               for k, cell in enumerate(row)).rstrip() for row in table)
