"""The FPGA commands of the ``pumactl`` CLI: ``export-vhdl``, ``hdl-report``,
``hdl-explore``, ``hdl-ranges`` and ``hil``.

The core's CLI adds them through the plugin registry (:data:`hdl_gen.plugin.PLUGIN`'s
``commands``); it never imports this package. The commands follow the core's
conventions: bad input is a :class:`~pumactl.spec.errors.PumactlError` (or the OS
refusing a file), which the core prints as its one line with exit 2; a failed check
exits 3; the heavy modules are imported inside each command, so ``pumactl --help``
stays fast.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from hdl_gen.toolchain import tools
from pumactl.spec.errors import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    CheckFailed,
    PumactlError,
    exit_code,
    reason,
)

DEFAULT_CONFIG = "fpga.yaml"  # a shipped config (pumactl.spec.shipped)
SYNTHESIS_TOOLS = ("yosys", "nextpnr-ecp5")  # the report's synthesis and place and route

SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a key, e.g. --set hdl.word_length=20 (value read as YAML).",
    metavar="KEY=VALUE")]


def _seconds(low: float, high: float):
    """A typer callback: a number of seconds in [low, high]; NaN and infinity are named as
    what they are (a range check alone calls NaN "not less than" the bound)."""
    import math

    def check(value: float | None) -> float | None:
        if value is None:
            return value
        if not math.isfinite(value):
            raise typer.BadParameter(f"{value} is not a number of seconds")
        if not low <= value <= high:
            raise typer.BadParameter(f"{value:g} s is outside {low:g} to {high:g} s")
        return value
    return check


TimeoutOpt = Annotated[float | None, typer.Option(
    "--tool-timeout", callback=_seconds(0.001, tools.MAX_TIMEOUT), metavar="SECONDS",
    help="Limit of each tool run (GHDL, Yosys, nextpnr); default PUMACTL_TOOL_TIMEOUT, "
         "else 3600 s.")]


def _say(text: str) -> None:
    typer.echo(text, err=True)


def _config(config: Path | None) -> Path:
    """CONFIG as given, or the shipped config of that name; the FPGA default if absent."""
    from pumactl.spec import shipped

    return shipped.path(DEFAULT_CONFIG) if config is None else shipped.resolve(config)


def _same_kind(err: BaseException, message: str) -> PumactlError:
    """``message`` as an error of the same exit code as ``err`` (a failed tool stays 3)."""
    return (CheckFailed if exit_code(err) == EXIT_FAILED else PumactlError)(message)


def _naming(folder: Path | None, body: Callable[[], None]) -> None:
    """Run ``body``; an OS error without a file name is named by the command's ``folder``."""
    try:
        body()
    except OSError as err:
        if err.filename or folder is None:
            raise
        raise PumactlError(f"{folder}: {err.strerror or err}") from None


def export_vhdl(
    config: Annotated[Path | None, typer.Argument(
        help="Scenario YAML with the controller and its hdl section (default: "
        "configs/fpga.yaml).", show_default=False, metavar="[CONFIG]")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Export folder (default: results/fpga/<time>-<name>).")] = None,
    set_: SetOpt = None,
    vectors: Annotated[int, typer.Option("--vectors", min=1, max=1_000_000,
                                         help="Test vectors for the testbench.")] = 2000,
    no_check: Annotated[bool, typer.Option("--no-check",
                                           help="Do not run the testbench in GHDL.")] = False,
    no_synth: Annotated[bool, typer.Option("--no-synth",
                                           help="Skip the Yosys synthesis report.")] = False,
    tool_timeout: TimeoutOpt = None,
    board: Annotated[str | None, typer.Option(
        "--board", help="Also build the board top's bitstream (.bit and .svf, or .fs) for "
        "this board, e.g. ulx3s-85f or tang-primer-20k (hdl_gen/catalog/boards.py).",
        show_default=False)] = None,
) -> None:
    """Export the controller as VHDL and Verilog with a self-checking testbench."""
    # the limit is scoped to this command, and a bad PUMACTL_TOOL_TIMEOUT is refused on
    # entry, before anything is written
    with tools.time_limit_of(tool_timeout):
        _export_vhdl(config, out, set_, vectors, no_check, no_synth, board)


def _export_vhdl(config: Path | None, out: Path | None, set_: list[str] | None,
                 vectors: int, no_check: bool, no_synth: bool, board: str | None) -> None:
    """The body of :func:`export_vhdl`, within its tool time limit."""
    from hdl_gen.catalog import boards
    from hdl_gen.flow.export import export
    from pumactl import spec
    from pumactl.io import jobs

    if board is not None:
        boards.board(board)  # an unknown board is refused before anything is written
    path = _config(config)
    scenario = spec.load(path, set_ or [])
    if not no_synth:  # a missing Yosys or nextpnr is refused before anything is written
        tools.require(SYNTHESIS_TOOLS, "--no-synth")
    folder = jobs.output_folder(out, "fpga", scenario.name)
    folder.parent.mkdir(parents=True, exist_ok=True)
    try:
        manifest = export(scenario, folder, source=str(path), n_vectors=vectors,
                          check=not no_check, progress=_say)
    except KeyboardInterrupt:
        _say("interrupted: nothing was written (an export folder appears only when complete)")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    try:
        _report(folder, not no_synth)
    except (PumactlError, OSError) as err:
        raise _same_kind(err, f"the export in {folder} is complete, but its report is not: "
                         f"{reason(err)}") from None
    except KeyboardInterrupt:
        _say(f"interrupted: the export in {folder} is complete, but its report is not; "
             f"build it with pumactl hdl-report {folder}")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    if board is not None:
        _bitstream(scenario, folder, board)
    typer.echo((folder / "operators.md").read_text())
    failed = False
    for key, label in (("ghdl", "GHDL"), ("icarus", "Icarus")):
        failed |= _simulation_verdict(manifest["checks"].get(key), label)
    typer.echo(f"export folder: {folder}")
    if failed:
        raise typer.Exit(EXIT_FAILED)


def _simulation_verdict(g: dict | None, label: str) -> bool:
    """Print one simulator's verdict; True when it ran and failed, or mismatched."""
    if not g:
        return False
    if g.get("ran"):
        verdict = "bit-exact" if g["passed"] else f"{g['mismatches']} MISMATCHES"
        typer.echo(f"{label}: {g['vectors']} vectors, {verdict} with the integer model")
        return not g["passed"]
    if g.get("failed"):
        typer.echo(f"error: {label} was found but the check failed: {g['reason']}", err=True)
        return True
    typer.echo(f"not checked in {label}: {g['reason']}")
    return False


def _bitstream(scenario, folder: Path, board: str) -> None:
    """Build the board's bitstream beside the export and print its figures."""
    from hdl_gen.flow import report as hdl_report
    from hdl_gen.flow import stages

    try:
        b = stages.board_bitstream(scenario, folder, board, progress=_say)
    except (PumactlError, OSError) as err:
        raise _same_kind(err, f"the export in {folder} is complete, but its bitstream is "
                         f"not: {reason(err)}") from None
    except KeyboardInterrupt:
        _say(f"interrupted: the export in {folder} is complete, but its bitstream is not")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    r = b["resources"]
    typer.echo(f"bitstream for the {b['title']}: {folder / b['bitstream']}"
               + (f" (and {b['svf']})" if b.get("svf") else "")
               + f"; {hdl_report.timing_text(b)}; LUTs {r['LUTs']['used']}, "
               f"registers {r['registers']['used']}; UART {b['baud']} baud; flash with: "
               f"{b['flash']}")


def _report(folder: Path, run_synthesis: bool) -> None:
    """Build and print the report; a synthesis that was asked for and did not run (the
    tool failed) is exit 3, never a report that says "fits: unknown" with exit 0."""
    from hdl_gen.flow import report as hdl_report
    from hdl_gen.flow import stages

    rep = stages.back_end(folder, run_synthesis=run_synthesis, progress=_say)
    typer.echo(hdl_report.terminal_table(rep))
    typer.echo(f"report: {folder / 'report.md'}")
    s = rep["synthesis"]
    if run_synthesis and not s["ran"]:
        typer.echo(f"error: the synthesis report was not produced: {s['reason']} (skip it "
                   "with --no-synth)", err=True)
        raise typer.Exit(EXIT_FAILED)
    g = rep.get("gatelevel", {})
    if g.get("ran"):
        verdict = "bit-exact" if g["passed"] else f"{g['mismatches']} MISMATCHES"
        typer.echo(f"gate level (the routed netlist in Icarus): {g['vectors']} of "
                   f"{g['of_vectors']} vectors, {verdict} with the integer model")
    if g.get("failed") or (g.get("ran") and not g["passed"]):
        typer.echo(f"error: the routed netlist does not match the integer model: "
                   f"{g.get('reason') or str(g.get('mismatches')) + ' mismatches'}", err=True)
        raise typer.Exit(EXIT_FAILED)
    r = rep.get("route", {})
    if run_synthesis and not r.get("ran") and r.get("reason") != "skipped":
        typer.echo(f"error: the routed figures were not produced: {r.get('reason')}",
                   err=True)
        raise typer.Exit(EXIT_FAILED)
    p = rep["proofs"]
    if run_synthesis and not (p["ran"] and p["proven"]):
        typer.echo(f"error: the control properties are not proven: "
                   f"{hdl_report.proof_line(p)}", err=True)
        raise typer.Exit(EXIT_FAILED)


def hdl_report(
    folder: Annotated[Path, typer.Argument(help="An export-vhdl folder.", show_default=False,
                                           metavar="DIR")],
    no_synth: Annotated[bool, typer.Option("--no-synth", help="Skip Yosys.")] = False,
    tool_timeout: TimeoutOpt = None,
) -> None:
    """Run the export's checks after its simulation again (synthesis, proofs, route,
    gate level, estimate), then report.json and report.md."""
    from pumactl.io import lock

    with tools.time_limit_of(tool_timeout):
        if not (folder / "manifest.json").is_file():
            raise PumactlError(f"{folder}: not an export folder (no manifest.json)")
        if not no_synth:
            tools.require(SYNTHESIS_TOOLS, "--no-synth")
        lock.acquire(folder)  # two reports rebuilt at once would mix their tools' output
        _report(folder, not no_synth)


def hdl_stage(
    stage: Annotated[str, typer.Argument(
        help="The stage to run again: convert, vectors, simulate, synthesise, prove, route, "
        "gatelevel, estimate, smc-only, bitstream or report.", show_default=False,
        metavar="STAGE")],
    folder: Annotated[Path, typer.Argument(help="An export-vhdl folder.", show_default=False,
                                           metavar="DIR")],
    board: Annotated[str | None, typer.Option(
        "--board", help="The bitstream stage's board (default: the folder's earlier one).",
        show_default=False)] = None,
    tool_timeout: TimeoutOpt = None,
) -> None:
    """Run one stage of an export again, alone, then its report (from the records)."""
    from hdl_gen.flow import stages
    from pumactl.io import lock

    if stage not in stages.STAGES:
        raise PumactlError(f"STAGE {stage!r}: not a stage; one of {', '.join(stages.ALL)}")
    with tools.time_limit_of(tool_timeout):
        if not (folder / "manifest.json").is_file():
            raise PumactlError(f"{folder}: not an export folder (no manifest.json)")
        lock.acquire(folder)  # one writer of the folder's files and records at a time
        if stage == "bitstream":
            scenario = stages.Context(folder, _say, {}).scenario
            b = stages.board_bitstream(scenario, folder, board, progress=_say)
            typer.echo(f"bitstream: {folder / b['bitstream']}")
            return
        rec = stages.run(stage, folder, progress=_say, board=board)
        if stage != "report" and (folder / "report.json").is_file():
            stages.report(folder)
        where = stages.record.path_of(folder, stage)
        if rec.failed:
            typer.echo(f"error: the {stage} stage failed: {rec.reason or 'see ' + str(where)}",
                       err=True)
            raise typer.Exit(EXIT_FAILED)
        if not rec.ran and rec.result is not None:
            typer.echo(f"error: the {stage} stage did not run: {rec.reason}", err=True)
            raise typer.Exit(EXIT_FAILED)
        typer.echo(f"{stage}: " + ("ran" if rec.ran else rec.reason)
                   + f" in {rec.seconds:.1f} s; record: {where}")


def hdl_explore(
    config: Annotated[Path | None, typer.Argument(
        help="Scenario YAML (default: configs/fpga.yaml).", show_default=False,
        metavar="[CONFIG]")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: results/explore/<time>).")] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Two designs and 2 s runs: a smoke test.")] = False,
    budget: Annotated[float, typer.Option(
        "--budget", min=0.0, max=1.0,
        help="Error budget: tracking RMS within this fraction of float.")] = 0.05,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Worker processes.")] = 2,
) -> None:
    """Explore word length, architecture, pipelining and gains: accuracy against area and speed."""
    from pumactl import spec
    from pumactl.io import jobs

    path = _config(config)
    result: dict = {}

    def body() -> None:
        from hdl_gen.design.fixed import from_scenario
        from hdl_gen.flow import explore

        # bad input before any folder exists: the FPGA datapath must be derivable
        from_scenario(spec.load(path), str(path))
        result.update(explore.run(str(path), folder, quick=quick, budget=budget,
                                  workers=workers, progress=_say))

    folder = jobs.output_folder(out, "explore")
    _naming(folder, body)
    typer.echo((folder / "explore.md").read_text())
    typer.echo(f"explore folder: {folder}")
    if not any(result["recommendation"].values()):
        raise typer.Exit(EXIT_FAILED)


def hdl_ranges(
    config: Annotated[Path | None, typer.Argument(
        help="FPGA scenario (default: configs/fpga.yaml).", show_default=False,
        metavar="[CONFIG]")] = None,
    sweep: Annotated[Path | None, typer.Option(
        "--sweep", help="Monte Carlo sweep applied to CONFIG (its base is replaced by "
        "CONFIG; default: configs/sweeps/hdl_ranges.yaml).")] = None,
    margin: Annotated[float, typer.Option(
        "--margin", min=1.0, max=100.0, help="Proposed range = margin x largest seen.")] = 1.25,
    samples: Annotated[int | None, typer.Option(
        "--samples", min=1, help="Cap the sweep's Monte Carlo draws.")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: results/hdl-ranges/<time>).")] = None,
) -> None:
    """Propose hdl.ranges from the closed loop over a Monte Carlo sweep, with the word
    lengths they imply and the saturations they would have had."""
    from hdl_gen.design.fixed import from_scenario
    from hdl_gen.flow import ranges
    from pumactl import spec
    from pumactl.batch import plan
    from pumactl.io import jobs
    from pumactl.spec import shipped

    path = _config(config)
    sweep_path = shipped.path("sweeps/hdl_ranges.yaml") if sweep is None else \
        shipped.resolve(sweep)
    from_scenario(spec.load(path), str(path))  # bad input before any folder
    plan.load(sweep_path, base=path, max_samples=1)
    folder = jobs.output_folder(out, "hdl-ranges")
    _naming(folder, lambda: ranges.run(path, sweep_path, folder, margin=margin,
                                       max_samples=samples, progress=_say))
    typer.echo((folder / "ranges.md").read_text())
    typer.echo((folder / "ranges.yaml").read_text())
    typer.echo(f"hdl-ranges folder: {folder}")


def hil(
    config: Annotated[Path | None, typer.Argument(
        help="FPGA scenario whose design the board runs (default: configs/fpga.yaml).",
        show_default=False, metavar="[CONFIG]")] = None,
    port: Annotated[str, typer.Option(
        "--port", help="The board's serial port, e.g. /dev/ttyUSB0.", show_default=False)] = "",
    baud: Annotated[int | None, typer.Option(
        "--baud", min=1200, max=12_000_000,
        help="UART baud rate; default the one the bitstream was built for (1 Mbaud, or "
             "the lowest FT231X rate a period's frames fit: 2 Mbaud for 6 joints).")] = None,
    timeout: Annotated[float, typer.Option("--timeout", callback=_seconds(0.001, 60.0),
                                           help="Seconds "
                                           "to wait for one reply before retrying.")] = 0.5,
    retries: Annotated[int, typer.Option("--retries", min=0, max=100, help="Retries of one "
                                         "request before the board counts as lost.")] = 5,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output root (default: the scenario's output.dir, 'results').")] = None,
    set_: SetOpt = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
) -> None:
    """Close the loop with the controller on a flashed board and the plant on this host,
    one frame per control period; write a run folder as `pumactl run` does."""
    import json
    import time

    from hdl_gen.host import hil as hil_mod
    from pumactl import spec
    from pumactl.batch import limits
    from pumactl.io import files
    from pumactl.io import runs as io

    started = time.perf_counter()
    if not port:
        raise PumactlError("--port: name the board's serial port, e.g. --port /dev/ttyUSB0")
    path = _config(config)
    scenario = spec.load(path, [*(set_ or []), "controller.arithmetic=fixed"])
    limits.check(scenario, str(path))  # the memory bound `run` applies, before the port
    if baud is None:  # the rate export-vhdl --board built the board top's UART for
        from hdl_gen.design import regmap
        from hdl_gen.design.fixed import from_scenario

        try:
            baud = regmap.link_baud(from_scenario(scenario, str(path)))
        except ValueError as err:
            raise PumactlError(f"{path}: {err}") from None
    root = out if out is not None else Path(scenario.output.dir)
    files.prepare_root(root)
    try:
        import serial
    except ImportError:
        raise PumactlError("pyserial is not installed; pip install pyserial") from None
    try:
        # exclusive: a second hil on the same port is refused here, not interleaved
        device = serial.Serial(port, baudrate=baud, timeout=min(timeout, 0.05),
                               exclusive=True)
    except (serial.SerialException, OSError, ValueError, OverflowError) as err:
        busy = "exclusively lock" in str(err) or "Resource temporarily unavailable" in str(err)
        raise PumactlError(f"--port {port}: " + (
            "in use by another program (another pumactl hil?); it was not touched" if busy
            else f"cannot open it: {err}")) from None
    link = hil_mod.Link(device, timeout=timeout, retries=retries)
    try:
        try:
            outcome, _board = hil_mod.run(scenario, link, config=str(config or path))
        except hil_mod.DesignMismatch as err:
            raise PumactlError(f"--port {port}: {reason(err)}; nothing was written") from None
        except hil_mod.BoardLost as err:
            raise PumactlError(f"--port {port}: {reason(err)}; nothing was written") from None
        except (serial.SerialException, OSError) as err:
            raise PumactlError(f"--port {port}: the port failed mid-run ({err}); "
                               "nothing was written") from None
        except KeyboardInterrupt:
            _say("interrupted: nothing was written (a run folder appears only when complete)")
            raise typer.Exit(EXIT_INTERRUPTED) from None
    finally:
        device.close()
    folder = io.write_run(outcome, root, command=io.command_line(),
                          wall_time=lambda: time.perf_counter() - started,
                          plots=scenario.output.plots and not no_plots,
                          keep_series=scenario.output.series)
    summary = {"port": port, "baud": baud, **link.stats.summary()}
    files.write_text(folder / "hil.json", json.dumps(summary, indent=2) + "\n")
    rt, period = summary["round_trip_ms"], summary["period_ms"]
    per = (f"; a control period on the host median {period['median']:.2f} ms, max "
           f"{period['max']:.2f} ms" if period["median"] is not None else "")
    typer.echo(f"frames {summary['frames']}, retries {summary['retries']} (timeouts "
               f"{summary['timeouts']}, bad replies {summary['reply_crc_errors']}, malformed "
               f"{summary['malformed_replies']}, stale {summary['stale_replies']}, requests "
               f"the board saw corrupted {summary['request_crc_errors']}); round trip "
               f"median {rt['median']:.2f} ms, max {rt['max']:.2f} ms{per}")
    status = outcome.metrics.for_run(0)["status"]
    typer.echo(f"status: {status}")
    if status == "diverged":
        d = outcome.result.divergence(0) or {}
        typer.echo(f"diverged at t = {d.get('time', float('nan')):.4g} s (joint "
                   f"{d.get('joint', '?')}), as pumactl run reports it", err=True)
    typer.echo(f"run folder: {folder}")
    if status == "diverged":
        raise typer.Exit(EXIT_FAILED)


def doctor(
    prepare: Annotated[bool, typer.Option(
        "--prepare", help="Compile what a first run would: the YoWASP tools (about a "
        "minute for Yosys) and the simulation kernel.")] = False,
    tool_timeout: TimeoutOpt = None,
) -> None:
    """List every external tool and compile cache: where, which version, its cache, and
    what a missing one disables. Exit 3 when a tool is missing or broken."""
    from hdl_gen.flow import doctor as doctor_mod

    with tools.time_limit_of(tool_timeout):
        rows = doctor_mod.check(prepare=prepare, progress=_say)
    typer.echo(doctor_mod.render(rows))
    missing = [r.name for r in rows if not r.ok]
    if missing:
        typer.echo(f"missing or not usable: {', '.join(missing)}", err=True)
        raise typer.Exit(EXIT_FAILED)


def register(app: typer.Typer) -> None:
    """Add the FPGA commands to the ``pumactl`` Typer ``app`` (the plugin's ``commands``)."""
    app.command("export-vhdl")(export_vhdl)
    app.command("hdl-report")(hdl_report)
    app.command("hdl-stage")(hdl_stage)
    app.command("hdl-explore")(hdl_explore)
    app.command("hdl-ranges")(hdl_ranges)
    app.command("hil")(hil)
    app.command("doctor")(doctor)
