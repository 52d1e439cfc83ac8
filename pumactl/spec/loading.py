"""Scenario files -> validated :class:`~pumactl.spec.scenario.Scenario` objects."""

from __future__ import annotations

from pathlib import Path

from pumactl.spec.errors import ConfigError, shown
from pumactl.spec.scenario import Scenario
from pumactl.spec.schema import build, to_plain
from pumactl.spec.yamlio import apply_override, parse_override, read_yaml


def from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate plain data into a :class:`Scenario`."""
    return build(Scenario, data, source)


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load a scenario file, apply ``KEY=VALUE`` overrides, and validate it.

    Raises
    ------
    ConfigError
        One line naming the file (and the override), the key path and the problem.
    """
    path = Path(path)
    data = read_yaml(path)
    applied: dict[str, str] = {}
    for text in overrides:
        key, value = parse_override(text, str(path))
        apply_override(data, key, value, f"{path} (--set {shown(text)})")
        applied[key] = text
    try:
        scenario = from_dict(data, str(path))
    except ConfigError as err:
        raise _blame_override(err, path, applied) from None
    return scenario


def _blame_override(err: ConfigError, path: Path, applied: dict[str, str]) -> ConfigError:
    """Name the ``--set`` that produced a bad value, if one did."""
    for key, text in applied.items():
        if err.key == key or err.key.startswith(key + ".") or err.key.startswith(key + "["):
            return ConfigError(f"{path} (--set {shown(text)})", err.key, err.problem)
    return err


def resolved_dict(scenario: Scenario) -> dict:
    """The scenario with every default filled in, as plain data (for config.resolved.yaml)."""
    return to_plain(scenario)
