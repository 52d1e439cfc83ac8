"""The ``pumactl`` command line: parse, load, call the library, print. No numerics here.

Exit codes: 0 success; 2 bad input (one line on stderr, nothing written);
3 the simulation diverged (the run folder is written, with status "diverged").
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Annotated

import typer

import pumactl
from pumactl.errors import PumactlError

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3

app = typer.Typer(
    name="pumactl",
    help="PUMA 560 sliding-mode control: simulate scenarios, measure, export to FPGA.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"pumactl {pumactl.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """PUMA 560 sliding-mode control: simulate scenarios, measure, export to FPGA."""


ConfigArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False,
                                           metavar="CONFIG")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a key, e.g. --set controller.K=300 (value read as YAML).",
    metavar="KEY=VALUE")]


@app.command()
def run(
    config: ConfigArg,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output root (default: the scenario's output.dir, 'results').")] = None,
    set_: SetOpt = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print metrics as JSON.")] = False,
) -> None:
    """Simulate a scenario and write a run folder with metrics, time series and figures."""
    started = time.perf_counter()
    from pumactl import config as config_mod
    from pumactl import io, report, runner

    try:
        scenario = config_mod.load(config, set_ or [])
        root = out if out is not None else Path(scenario.output.dir)
        io.prepare_root(root)
        outcome = runner.run_scenario(scenario)
        folder = io.write_run(outcome, root, command=io.command_line(),
                              wall_time=lambda: time.perf_counter() - started,
                              plots=scenario.output.plots and not no_plots,
                              timeseries=scenario.output.timeseries)
    except PumactlError as err:
        raise _fail(str(err)) from None
    metrics = outcome.metrics.for_run(0)
    if as_json:
        typer.echo(json.dumps({**metrics, "run_dir": str(folder)}, indent=2))
    else:
        typer.echo(report.metrics_table(metrics))
        typer.echo(report.status_line(outcome))
        typer.echo(f"run folder: {folder}")
    if metrics["status"] == "diverged":
        if as_json:
            typer.echo(report.status_line(outcome), err=True)
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def validate(config: ConfigArg, set_: SetOpt = None) -> None:
    """Check a scenario file against the schema without running it."""
    from pumactl import config as config_mod

    try:
        scenario = config_mod.load(config, set_ or [])
    except PumactlError as err:
        raise _fail(str(err)) from None
    typer.echo(f"{config}: ok ({scenario.controller.type}, {scenario.trajectory.type}, "
               f"{scenario.disturbance.type}, {scenario.sim.duration:g} s at "
               f"{scenario.controller.rate:g} Hz)")


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)
