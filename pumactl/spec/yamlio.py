"""Reading YAML documents and applying ``--set KEY=VALUE`` overrides to plain data.

Scenario files, sweep specs and ``--set`` values are all read here, with one
loader (safe YAML with YAML 1.2 floats), and every problem is a
:class:`~pumactl.spec.errors.ConfigError` naming the file and, where there is
one, the key.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from pumactl.spec.errors import ConfigError


class _Loader(yaml.SafeLoader):
    """Safe YAML with YAML 1.2 floats: PyYAML alone reads ``1e-10`` as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""", re.X),
    list("-+0123456789"),
)


def yaml_load(text: str):
    """Parse YAML text the way scenario files are parsed."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """``"controller.K=300"`` -> ``("controller.K", 300)``; the value is read as YAML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"{source} (--set {text})", "",
                          "expected KEY=VALUE, e.g. controller.K=300")
    try:
        value = yaml_load(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        raise ConfigError(f"{source} (--set {text})", key,
                          f"value is not valid YAML: {_yaml_problem(err)}") from None
    return key, value


def apply_override(data: dict, key: str, value: Any, source: str) -> None:
    """Set dotted ``key`` in nested ``data`` in place, creating mappings on the way."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(source, ".".join(parts[: i + 1]),
                              f"is {child!r}, not a mapping, so {key} cannot be set")
        node = child
    node[parts[-1]] = value


def read_yaml(path: Path) -> dict:
    """Read a YAML mapping from ``path``, or raise ConfigError naming the file."""
    source = str(path)
    if not path.exists():
        raise ConfigError(source, "", "no such file")
    if not path.is_file():
        raise ConfigError(source, "", "not a file")
    try:
        data = yaml_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a UTF-8 text file") from None
    except yaml.YAMLError as err:
        raise ConfigError(source, "", f"malformed YAML: {_yaml_problem(err)}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(source, "",
                          f"expected a mapping of keys at the top, got {type(data).__name__}")
    return data


def _yaml_problem(err: yaml.YAMLError) -> str:
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or str(err).splitlines()[0]
    if mark is not None:
        return f"{problem} (line {mark.line + 1}, column {mark.column + 1})"
    return problem


