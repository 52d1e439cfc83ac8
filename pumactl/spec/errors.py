"""Exceptions that the CLI turns into one-line messages and exit codes.

Errors are typed objects from where they are raised to where they are printed:
a schema check raises :class:`FieldError` with its key, the loader prefixes the
key path and adds the file, and the CLI prints :class:`ConfigError` as it is.
"""

from __future__ import annotations

from pathlib import Path

# The exit codes every command shares (the README's "Exit codes").
EXIT_BAD_INPUT = 2     # one line on stderr naming the file, the key and the problem
EXIT_FAILED = 3        # a run diverged, a sweep broke a bound, a check failed
EXIT_INTERRUPTED = 130  # Ctrl-C or SIGTERM


def reason(err: Exception, where: Path | str | None = None) -> str:
    """One line for a user-fixable error: our own, or the OS refusing a file (a full
    disk, a read-only folder, a path that vanished), named by the file, else by
    ``where`` (the command's output folder)."""
    if isinstance(err, OSError):
        name = err.filename or where or "the output folder"
        return f"{name}: {err.strerror or err}"
    return str(err)


SHOWN_CHARACTERS = 80  # of a key or an override echoed in a message


def shown(text: str, limit: int = SHOWN_CHARACTERS) -> str:
    """``text`` as a message may echo it: control, format (right-to-left overrides,
    zero-width) and separator characters escaped as ``\\uXXXX``, and cut to ``limit``
    characters with the full length said, so that a hostile key can neither forge
    nor flood the one-line message."""
    import unicodedata

    out = "".join(f"\\u{ord(c):04x}" if unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co",
                                                                    "Cn", "Zl", "Zp")
                  else c for c in text)
    if len(out) > limit:
        return f"{out[:limit]}... ({len(text):,} characters)"
    return out


class PumactlError(Exception):
    """An error the user can fix; the CLI prints it on one line, exit code 2."""

    exit_code = EXIT_BAD_INPUT


class CheckFailed(PumactlError):
    """A check or an external tool that ran and failed (a GHDL analysis error, a crashed
    testbench, a synthesis or route that stopped): exit code 3, never "not checked"."""

    exit_code = EXIT_FAILED


def exit_code(err: BaseException) -> int:
    """The exit code a user-fixable error ends the command with (2, or 3 for a failure)."""
    return getattr(err, "exit_code", EXIT_BAD_INPUT) if isinstance(err, PumactlError) \
        else EXIT_BAD_INPUT


class FieldError(ValueError):
    """A bad value found by a schema check, relative to the section that raised it.

    Raised by ``__post_init__`` checks, field checks and plugin checks. It is a
    ``ValueError`` so that pydantic records it with the location of the section;
    the loader reads it back as this object (never as text) and turns it into a
    :class:`ConfigError` with the full key path and the file.

    Parameters
    ----------
    key : str
        Dotted key relative to the section being built (``""``: the section itself).
    problem : str
        What is wrong, with the offending value.
    """

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}" if key else problem)
        self.key, self.problem = key, problem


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
        where = f"{source}: {shown(key)}" if key else source
        super().__init__(f"{where}: {problem}")
