"""What every ``pumactl`` command shares: the Typer app, the error convention (one line,
an exit code), the option aliases, the shipped-config lookup and the resumable
commands' guard. No numerics here.

Exit codes: 0 success; 2 bad input (one line on stderr, nothing written);
3 the simulation diverged or a check failed; 130 interrupted.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

from pumactl.spec.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    PumactlError,
    exit_code,
    reason,
)
from pumactl.spec.errors import EXIT_FAILED as EXIT_DIVERGED  # run: diverged; sweep: a bound

__all__ = ["EXIT_DIVERGED", "EXIT_INTERRUPTED", "ConfigArg", "ExecutorOpt", "NoPlotsOpt",
           "SchedulerOpt", "SetOpt", "WorkersOpt", "app"]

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


def _config_path(config: Path) -> Path:
    """CONFIG as given, or the shipped config of that name (``configs/fpga.yaml`` works
    from any folder once pumactl is installed)."""
    from pumactl.spec import shipped

    return shipped.resolve(config)


def _check_resumable_options(executor: str, resume: bool, out: Path | None, what: str) -> None:
    """The options ``sweep`` and ``tune`` share, checked before anything is read."""
    if executor not in ("process", "dask", "serial"):
        raise _fail(f"--executor: must be process, dask or serial, got {executor!r}")
    if resume and out is None:
        raise _fail(f"--resume needs --out, the folder of the {what} to continue")


@contextmanager
def _resumable(command: str, spec: Path, kept: str, out: Path | None
               ) -> Iterator[list[Path | None]]:
    """Run a resumable command's body: a user-fixable error is one line naming the output
    folder, and Ctrl-C or SIGTERM says what is kept and how to continue. Yields a
    one-item list the body sets to the output folder once it is chosen (``--out`` until
    then, so an OS error before the choice still names it)."""
    target: list[Path | None] = [out]
    try:
        yield target
    except (PumactlError, OSError) as err:
        raise _fail(reason(err, target[0]), exit_code(err)) from None
    except KeyboardInterrupt:
        if target[0] is None or not target[0].exists():
            # stopped before its first result was saved: the new folder was removed
            typer.echo(f"interrupted before any {kept[:-1]} finished: nothing was written",
                       err=True)
        else:
            typer.echo(f"interrupted: finished {kept} are kept in {target[0]}; continue "
                       f"with pumactl {command} {spec} --out {target[0]} --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None


def _compile_notice() -> None:
    """Say why the first run after an install is slower than the next ones."""
    from pumactl.sim import kernel

    if kernel.announce_default():
        typer.echo("compiling the simulation kernel (first run after install only, "
                   "about a minute)...", err=True)


ConfigArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False,
                                           metavar="CONFIG")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a key, e.g. --set controller.K=300 (value read as YAML).",
    metavar="KEY=VALUE")]
# The options several commands take, spelled once (each command says its own default)
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", min=1, help="Worker processes (default: the core count).")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Dask scheduler address, tcp://host:port (implies dask).")]
NoPlotsOpt = Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")]


def ExecutorOpt(help_text: str):  # noqa: N802 (an alias of a typer option, as the others)
    """The ``--executor`` option with the command's own help (its default differs)."""
    return Annotated[str, typer.Option("--executor", help=help_text)]
