"""``pumactl run``, ``arm``, ``validate``, ``schema`` and ``configs``: the commands on one
scenario or file. Parse, call the library, print."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Annotated

import typer

from pumactl.app.cli_common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    ConfigArg,
    NoPlotsOpt,
    SetOpt,
    _compile_notice,
    _config_path,
    _fail,
    app,
)
from pumactl.spec.errors import PumactlError, reason


@app.command()
def run(
    config: ConfigArg,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output root (default: the scenario's output.dir, 'results').")] = None,
    set_: SetOpt = None,
    no_plots: NoPlotsOpt = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print metrics as JSON.")] = False,
) -> None:
    """Simulate a scenario and write a run folder with metrics, time series and figures."""
    started = time.perf_counter()
    from pumactl.app import terminal
    from pumactl.batch import limits, runner
    from pumactl.io import files
    from pumactl.io import runs as io
    from pumactl.spec import load

    outcome = None
    try:
        config = _config_path(config)
        scenario = load(config, set_ or [])
        limits.check(scenario, str(config))
        root = out if out is not None else Path(scenario.output.dir)
        files.prepare_root(root)
        _compile_notice()
        outcome = runner.run_scenario(scenario)
        folder = io.write_run(outcome, root, command=io.command_line(),
                              wall_time=lambda: time.perf_counter() - started,
                              plots=scenario.output.plots and not no_plots,
                              keep_series=scenario.output.series)
    except (PumactlError, OSError) as err:
        # the folder could not be written; if the run had diverged, say that too (exit 3)
        diverged = terminal.divergence(outcome) if outcome is not None else None
        if diverged:
            raise _fail(f"{reason(err)}; and the run had {diverged}", EXIT_DIVERGED) from None
        raise _fail(reason(err)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted: nothing was written (a run folder appears only when "
                   "complete)", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    metrics = outcome.metrics.for_run(0)
    if as_json:
        typer.echo(json.dumps({**metrics, "run_dir": str(folder)}, indent=2))
    else:
        typer.echo(terminal.metrics_table(metrics))
        typer.echo(terminal.status_line(outcome))
        typer.echo(f"run folder: {folder}")
    if metrics["status"] == "diverged":
        if as_json:
            typer.echo(terminal.status_line(outcome), err=True)
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def arm(name: Annotated[str, typer.Argument(
        help="A URDF file, a DH table (YAML), or a shipped arm: puma560_6dof, ur5.",
        show_default=False, metavar="ARM")],
        lumped: Annotated[bool, typer.Option(
            "--lumped", help="A URDF's inertias are identified values: keep positive "
            "definiteness, drop the triangle inequality.")] = False) -> None:
    """Read a serial arm and print its joints and dynamics at two poses; write nothing."""
    from pumactl.plant import arm_files

    try:
        chain = arm_files.load(name, consistency="lumped" if lumped else "strict")
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None
    for line in arm_files.summary(chain):
        typer.echo(line)


@app.command()
def validate(config: Annotated[Path, typer.Argument(
        help="A scenario, sweep spec or FPGA config (YAML).", show_default=False,
        metavar="CONFIG")], set_: SetOpt = None) -> None:
    """Check a scenario or a sweep spec without running it; write nothing.

    A sweep spec is expanded and every run validated; the run count, the batches
    and the memory estimate are printed.
    """
    from pumactl.app import validation

    try:
        lines = validation.validate(_config_path(config), set_ or [])
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None
    for line in lines:
        typer.echo(line)


@app.command()
def schema(
    kind: Annotated[str, typer.Argument(help="scenario, sweep or tune.", show_default=True,
                                        metavar="[scenario|sweep|tune]")] = "scenario",
) -> None:
    """Print the JSON Schema of scenario files (or of sweep or tune specs), for editors."""
    from pumactl.spec import json_schema

    try:
        typer.echo(json.dumps(json_schema(kind), indent=1))
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None


configs_app = typer.Typer(help="The shipped configs: list them, or copy them out to edit.",
                          invoke_without_command=True, no_args_is_help=False)
app.add_typer(configs_app, name="configs")


@configs_app.callback()
def configs_list(ctx: typer.Context) -> None:
    """List the shipped configs (scenarios, sweeps, the FPGA config)."""
    if ctx.invoked_subcommand is not None:
        return
    from pumactl.spec import shipped

    typer.echo(f"shipped configs in {shipped.root()}:")
    for name in shipped.names():
        typer.echo(f"  {name}")
    typer.echo("copy them out to edit: pumactl configs copy DIR")


@configs_app.command("copy")
def configs_copy(
    dest: Annotated[Path, typer.Argument(help="A new (or empty) folder.", show_default=False,
                                         metavar="DIR")],
) -> None:
    """Copy every shipped config into DIR, keeping the folders (sweeps find their bases)."""
    from pumactl.io.shipped_copy import copy_shipped

    try:
        names = copy_shipped(dest)
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None
    typer.echo(f"{len(names)} configs copied to {dest}")
