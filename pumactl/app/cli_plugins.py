"""The plugins' commands hosted on the ``pumactl`` app, found through the registry
(this package imports none of them), and the hint for a command a plugin should have
brought."""

from __future__ import annotations

import functools

import typer

from pumactl.app.cli_common import _fail, app
from pumactl.spec.errors import EXIT_INTERRUPTED, PumactlError, exit_code, reason


class _PluginCommands:
    """What a plugin's ``commands(app)`` is given: ``command(name)`` as on a Typer app,
    each command wrapped in the core's conventions (a ``PumactlError`` or an OS error
    is the one line with exit 2; Ctrl-C is exit 130)."""

    def __init__(self, target: typer.Typer) -> None:
        self.target = target

    def command(self, name: str, **kwargs):
        def decorate(fn):
            @functools.wraps(fn)
            def wrapped(*args, **kw):
                try:
                    return fn(*args, **kw)
                except (PumactlError, OSError) as err:
                    raise _fail(reason(err), exit_code(err)) from None
                except KeyboardInterrupt:
                    typer.echo("interrupted", err=True)
                    raise typer.Exit(EXIT_INTERRUPTED) from None
            return self.target.command(name, **kwargs)(wrapped)
        return decorate


_plugins_added = False


def add_plugin_commands() -> None:
    """Add each plugin's commands (the FPGA side's export-vhdl, hdl-report, hdl-explore
    and hdl-ranges), found through the registry: this package imports none of them.
    Once per process; :func:`main` calls it."""
    global _plugins_added
    if _plugins_added:
        return
    _plugins_added = True
    from pumactl.spec import registry

    for plugin in registry.plugins():
        if plugin.commands is not None:
            plugin.commands(_PluginCommands(app))


def _core_command(args: list[str]) -> bool:
    """Whether ``args`` name one of this module's commands (or ``--version``): then the
    plugins' commands are not needed, and loading the plugins (pydantic, the plugin's
    own imports) is not paid for by ``pumactl --version`` or ``pumactl configs``."""
    if not args:
        return False
    return args[0] == "--version" or args[0] in _command_names()


def _command_names() -> set[str]:
    """The commands and command groups registered on ``app`` so far."""
    return ({c.name or c.callback.__name__ for c in app.registered_commands}
            | {g.name for g in app.registered_groups})


def _missing_command_hint(args: list[str]) -> str:
    """A command that is not there, when a plugin did not load: say which plugin and why,
    in the same line (the plugins have been asked for their commands by then)."""
    from pumactl.spec import registry

    asked = args[0] if args and not args[0].startswith("-") else None
    failed = registry.failures() if asked and asked not in _command_names() else []
    if not failed:
        return ""
    return (f"; {'; '.join(failed)}, so its commands are missing (reinstall pumactl: "
            "pip install pumactl)")
