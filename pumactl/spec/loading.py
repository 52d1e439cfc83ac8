"""Scenario files -> validated :class:`~pumactl.spec.scenario.Scenario` objects."""

from __future__ import annotations

from pathlib import Path

from pumactl.spec import arms
from pumactl.spec.errors import ConfigError, shown
from pumactl.spec.scenario import Scenario
from pumactl.spec.schema import build, joints, to_plain
from pumactl.spec.yamlio import apply_override, parse_override, read_yaml


def from_dict(data: dict, source: str = "<scenario>", base: Path | None = None) -> Scenario:
    """Validate plain data into a :class:`Scenario`; a relative ``plant.arm`` is read
    against ``base`` (the scenario's folder; default: the working folder)."""
    plant = data.get("plant") if isinstance(data, dict) else None
    arm = plant.get("arm") if isinstance(plant, dict) else None
    if arm is None:
        return build(Scenario, data, source)
    if not isinstance(arm, str) or not arm or "\0" in arm:  # (a NUL names no file)
        raise ConfigError(source, "plant.arm", f"expected the name or path of an arm, got "
                          f"{arm!r}")
    resolved = arms.resolve(arm, base)
    locked = plant.get("locked") or []
    if not isinstance(locked, list) or not all(isinstance(x, str) for x in locked):
        raise ConfigError(source, "plant.locked", "expected a list of joint names")
    n = arms.joint_count(resolved, locked, source)
    data = {**data, "plant": {**plant, "arm": resolved}}
    with joints(n):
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
        scenario = from_dict(data, str(path), path.parent)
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
