"""The ``pumactl`` command line: the app, its commands (one module per family), the
version, the one-line warnings and the signals. No numerics here.

The commands live by job: :mod:`.cli_run` (run, arm, validate, schema, configs),
:mod:`.cli_batch` (sweep, tune, reproduce), the plugins' through :mod:`.cli_plugins`;
what they share (the app, errors, option aliases) is :mod:`.cli_common`, the progress
bar :mod:`.cli_progress`.

Exit codes: 0 success; 2 bad input (one line on stderr, nothing written);
3 the simulation diverged (the run folder is written, with status "diverged").
"""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer

import pumactl
from pumactl.app import cli_batch, cli_run  # noqa: F401  (their commands join the app)
from pumactl.app.cli_common import app
from pumactl.app.cli_plugins import _core_command, _missing_command_hint, add_plugin_commands
from pumactl.spec.errors import EXIT_BAD_INPUT, EXIT_INTERRUPTED

__all__ = ["add_plugin_commands", "app", "main"]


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


_show_warning = warnings.showwarning


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """pumactl's own warnings (a deprecated key, a plugin that did not load) as one
    ``warning:`` line on stderr; any other warning as Python shows it."""
    if category.__module__.startswith("pumactl."):
        typer.echo(f"warning: {message}", err=True)
    else:
        _show_warning(message, category, filename, lineno, file, line)


def _terminate_as_interrupt(signum, frame) -> None:
    """SIGTERM (a scheduler, ``kill``) is handled as Ctrl-C: what is finished is kept."""
    raise KeyboardInterrupt


def main() -> None:
    """Console-script entry point."""
    import signal

    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    warnings.showwarning = _one_line_warning
    if not _core_command(sys.argv[1:]):
        add_plugin_commands()  # a plugin's command, --help, or a name to look up
    from pumactl.io import lock

    try:
        # not standalone: a usage error comes back to us, to print as the one line
        # every other bad input gets (Typer would draw a box over several lines)
        code = app(standalone_mode=False)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except typer.exceptions.TyperException as err:
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        command = f" {err.ctx.command_path}" if getattr(err, "ctx", None) else ""
        typer.echo(f"error:{command}: {' '.join(message.split())} (see --help)"
                   f"{_missing_command_hint(sys.argv[1:])}", err=True)
        sys.exit(getattr(err, "exit_code", EXIT_BAD_INPUT))
    finally:
        lock.release_all()  # every output folder this command claimed is free again

    sys.exit(code if isinstance(code, int) else 0)
