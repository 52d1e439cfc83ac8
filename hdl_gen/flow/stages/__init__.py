"""The export as stages: each reads files of the export folder, writes its own, and
leaves a record (:mod:`hdl_gen.flow.stages.record`).

=============  ==================================================  =====================
stage          what it does                                        tools
=============  ==================================================  =====================
convert        the design in VHDL and Verilog (MyHDL)              none
vectors        the integer model's vectors and both testbenches    none
simulate       the testbenches in GHDL (VHDL) and Icarus (Verilog) ghdl, iverilog
synthesise     Yosys ``synth_xilinx -family xc3se``                yosys
prove          the control properties, Yosys ``sat -tempinduct``   yosys
route          Yosys and nextpnr on the route target, per seed     yosys, nextpnr
gatelevel      the routed netlist in Icarus, on the vectors        iverilog
estimate       the Spartan-3E timing model on the netlist          none
smc-only       the SMC-only datapath synthesised and estimated     yosys
bitstream      the board top synthesised, routed and packed        yosys, nextpnr, packer
report         ``report.json`` and ``report.md`` from the records  none
=============  ==================================================  =====================

``pumactl export-vhdl`` runs them in this order (``bitstream`` with ``--board``);
``pumactl hdl-stage STAGE DIR`` runs one again in a finished export folder, then the
report. A stage reads what the stages before it wrote, from the folder, never from
memory: so it can run alone.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hdl_gen.flow import bitstream
from hdl_gen.flow.stages import back, front, record
from hdl_gen.flow.stages.context import Context
from hdl_gen.flow.stages.record import Record, hashed, read, write
from hdl_gen.toolchain import tools
from pumactl.spec import PumactlError
from pumactl.spec.errors import CheckFailed


def _bitstream(ctx: Context) -> dict:
    """The board's bitstream: the ``board`` option, else the board of the folder's
    earlier bitstream record."""
    earlier = ctx.earlier("bitstream") or {}
    board_name = ctx.option("board") or earlier.get("board")
    if not board_name:
        raise PumactlError(f"{ctx.folder}: name the board (--board); this export has no "
                           "bitstream yet")
    return bitstream.build_bitstream(ctx.scenario, ctx.folder, board_name,
                                     ctx.option("seeds"), ctx.progress)


def _render(ctx: Context) -> dict:
    from hdl_gen.flow import report as report_module

    rendered = report_module.render(ctx.folder)
    return {"ran": True, "stale": rendered.get("stale", {})}


@dataclass(frozen=True)
class Stage:
    """One stage: its body, and the files it reads and writes (globs in the folder)."""

    name: str
    body: Callable[[Context], dict | None]
    reads: tuple[str, ...]
    writes: tuple[str, ...]


DESIGN = ("pumactl_controller.vhd", "pck_myhdl_011.vhd", "pumactl_controller.v")
STAGES: dict[str, Stage] = {s.name: s for s in (
    Stage("convert", front.convert, ("config.resolved.yaml",), (*DESIGN, "operators.md")),
    Stage("vectors", front.vectors, ("config.resolved.yaml", "pumactl_controller.v"),
          ("vectors.txt", "tb_pumactl_controller.vhd", "tb_pumactl_controller.v")),
    Stage("simulate", front.simulate, (*DESIGN, "vectors.txt", "tb_pumactl_controller.*"),
          ()),
    Stage("synthesise", back.synthesise, ("pumactl_controller.v",),
          ("yosys.log", "stat.json", "netlist.json")),
    Stage("prove", back.prove, ("pumactl_controller.v",), ("proof*", "gain_fanout.json")),
    Stage("route", back.route, ("pumactl_controller.v",), ("route-*", "gate-*.v")),
    Stage("gatelevel", back.gatelevel, ("gate-*.v", "vectors.txt", "config.resolved.yaml"),
          ("vectors-gate.txt", "tb_gate_*.v")),
    Stage("estimate", back.estimate, ("netlist.json",), ()),
    Stage("smc-only", back.smc_only, ("config.resolved.yaml",), ("smc_only/*",)),
    Stage("bitstream", _bitstream, ("config.resolved.yaml",),
          ("pumactl_board.v", "*.lpf", "*.cst", "*.bit", "*.svf", "*.fs", "board*")),
    Stage("report", _render, ("manifest.json", *(f"stages/{n}.json" for n in (
        "synthesise", "prove", "route", "gatelevel", "estimate", "smc-only", "bitstream"))),
          ("report.json", "report.md")),
)}
FRONT = ("convert", "vectors", "simulate")     # inside the export's staged folder
BACK = ("synthesise", "prove", "route", "gatelevel", "estimate", "smc-only")
ALL = (*record.STAGE_ORDER, "report")   # FRONT, BACK, then bitstream and the report


def run(name: str, folder: Path, *, progress=print, **options) -> Record:
    """Run stage ``name`` in ``folder`` and write its record; return the record.

    ``options`` reach the stage's body (:class:`~hdl_gen.flow.stages.context.Context`):
    ``scenario``, ``design``, ``source``, ``n_vectors``, ``seed``, ``check``, ``run_synthesis``,
    ``run_route``. A body that raises leaves a record saying so (``failed``), then the
    error goes on.
    """
    stage = STAGES[name]
    folder = Path(folder)
    if (folder / record.MANIFEST).is_file():  # the ledger goes into it: readable first
        from hdl_gen.flow.report import read_manifest

        read_manifest(folder)
    here = f"{folder.resolve()}/"  # commands are recorded relative to the folder
    ctx = Context(folder, progress, options)
    started = time.monotonic()
    with tools.recording() as calls:
        try:
            result = stage.body(ctx)
        except BaseException as err:
            write(folder, Record(name, False, None, reason=str(err) or type(err).__name__,
                                 failed=True, seconds=time.monotonic() - started,
                                 commands=_relative(calls, here),
                                 inputs=hashed(folder, stage.reads)))
            raise
    if result is None:
        ran, reason = False, "does not apply to this design"
    else:
        ran, reason = bool(result.get("ran", True)), str(result.get("reason") or "")
    failed = bool(result and (result.get("failed") or result.get("passed") is False))
    rec = Record(name, ran, result, reason=reason, failed=failed,
                 seconds=time.monotonic() - started, commands=_relative(calls, here),
                 inputs=hashed(folder, stage.reads),
                 outputs=hashed(folder, stage.writes) if ran else {})
    write(folder, rec)
    return rec


def _relative(calls: list[dict], here: str) -> list[dict]:
    """The recorded commands with the folder's own path left out (an export runs in a
    staged folder that is renamed when complete)."""
    return [{**c, "command": c["command"].replace(here, "")} for c in calls]


def report(folder: Path) -> dict:
    """Render the report from the records (the ``report`` stage); return it."""
    run("report", folder)
    return json.loads((Path(folder) / "report.json").read_text(encoding="utf-8"))


def board_bitstream(scenario, folder: Path, board_name: str | None, seeds: int | None = None,
                    progress=print) -> dict:
    """The ``bitstream`` stage for ``board_name`` (None: the folder's earlier board), then
    the report when the folder has one; return the bitstream's figures.

    Raises
    ------
    PumactlError
        No board is named and none was built before, or a tool is missing or failed.
    CheckFailed
        The route misses the board's clock (the record and the report are written).
    """
    folder = Path(folder)
    rec = run("bitstream", folder, progress=progress, scenario=scenario, board=board_name,
              seeds=seeds)
    result = rec.result
    if (folder / "report.json").is_file():
        report(folder)
    if not result["met"]:
        raise CheckFailed(f"the board top misses the {result['title']}'s "
                          f"{result['clock_mhz']:g} MHz clock (Fmax {result['fmax_mhz']:.1f} "
                          f"MHz); see {folder / 'board-route.log'}")
    return result


def back_end(folder: Path, *, run_synthesis: bool = True, run_route: bool = True,
             progress=print) -> dict:
    """Run the stages after the export's (synthesis to the SMC-only row) in an export
    folder, then the report; return the report."""
    for name in BACK:
        run(name, folder, progress=progress, run_synthesis=run_synthesis,
            run_route=run_route)
    return report(folder)


__all__ = ["ALL", "BACK", "FRONT", "STAGES", "Context", "Record", "Stage", "back_end",
           "board_bitstream", "read", "record", "report", "run"]
