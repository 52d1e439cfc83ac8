"""Exceptions that the CLI turns into one-line messages and exit codes."""

from __future__ import annotations


class PumactlError(Exception):
    """An error the user can fix; the CLI prints it on one line, exit code 2."""


class ConfigError(PumactlError):
    """A scenario file, or an override, that does not fit the schema.

    Parameters
    ----------
    source : str
        Where the value came from: a file path, or ``"<file> (--set key=value)"``.
    key : str
        Dotted key path, e.g. ``"controller.K"``; empty for the whole document.
    problem : str
        What is wrong, with the offending value.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {problem}")
