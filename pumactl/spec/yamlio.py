"""Reading YAML documents and applying ``--set KEY=VALUE`` overrides to plain data.

Scenario files, sweep specs and ``--set`` values are all read here, with one
loader (safe YAML with YAML 1.2 floats), and every problem is a
:class:`~pumactl.spec.errors.ConfigError` naming the file and, where there is
one, the key.

PyYAML reads YAML 1.1, where some plain scalars mean something else than in YAML 1.2
(what editors, linters and most other tools read): ``020`` is 16 (octal) in 1.1 and 20
in 1.2, ``yes``/``no``/``on``/``off`` are booleans in 1.1 and strings in 1.2, ``1:30``
is 90 in 1.1, ``0b11`` and ``1_000`` are integers in 1.1 only, and ``<<`` merges
mappings in 1.1 only. pumactl does not guess which the author meant: each is refused in
one line that says both readings and how to write the value unambiguously.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from pumactl.spec.errors import ConfigError, shown

# What one document may cost before anything is validated: a scenario or sweep file
# is a few KiB; these bounds refuse a file that would take minutes or gigabytes.
MAX_FILE_BYTES = 10 * 2**20      # 10 MiB
MAX_VALUES = 1_000_000           # scalars, lists and mappings, with YAML aliases expanded


class DuplicateKey(yaml.YAMLError):
    """A mapping names a key twice (YAML would silently keep the last)."""

    def __init__(self, key: str, first: int, second: int) -> None:
        super().__init__(f"duplicate key {key!r}")
        self.key, self.first, self.second = key, first, second


class Ambiguous(yaml.YAMLError):
    """A plain scalar or a merge key that YAML 1.1 and YAML 1.2 read differently."""

    def __init__(self, problem: str, mark) -> None:
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


_BOOL_1_1 = {"yes", "no", "on", "off"}
_INT_1_1 = (
    (re.compile(r"^[-+]?0[0-9_]+$"), "an integer with a leading zero is octal in YAML 1.1 "
     "and decimal in YAML 1.2; write it without the zero ({plain}), or quote it"),
    (re.compile(r"^[-+]?0b[01_]+$"), "a binary integer exists in YAML 1.1 only; write it "
     "in decimal"),
    (re.compile(r"^[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+$"), "a sexagesimal number (base 60) "
     "in YAML 1.1 and a string in YAML 1.2; write the number, or quote the string"),
    (re.compile(r"^[-+]?(?:0x)?[0-9a-fA-F]*_[0-9a-fA-F_]*$"), "digits with underscores are "
     "a number in YAML 1.1 and a string in YAML 1.2; write it without them"),
)


class _Loader(yaml.SafeLoader):
    """Safe YAML with YAML 1.2 floats (PyYAML alone reads ``1e-10`` as a string), no
    duplicate keys, and no scalar that YAML 1.1 and 1.2 read differently."""

    def construct_yaml_bool(self, node):
        if node.value.lower() in _BOOL_1_1:
            raise Ambiguous(f"{node.value!r} is a boolean in YAML 1.1 and a string in YAML "
                            f"1.2; write true or false, or quote it", node.start_mark)
        return super().construct_yaml_bool(node)

    def construct_yaml_int(self, node):
        for pattern, why in _INT_1_1:
            if pattern.match(node.value):
                plain = node.value.replace("_", "").lstrip("+-").lstrip("0") or "0"
                raise Ambiguous(f"{node.value}: {why.format(plain=plain)}", node.start_mark)
        return super().construct_yaml_int(node)

    def construct_yaml_octal_1_2(self, node):
        raise Ambiguous(f"{node.value}: an octal integer in YAML 1.2 and a string in YAML "
                        "1.1; write it in decimal, or quote it", node.start_mark)

    def construct_yaml_float(self, node):
        if "_" in node.value:
            raise Ambiguous(f"{node.value}: digits with underscores are a number in YAML 1.1 "
                            "and a string in YAML 1.2; write it without them", node.start_mark)
        if ":" in node.value:
            raise Ambiguous(f"{node.value}: a sexagesimal number (base 60) in YAML 1.1 and "
                            "a string in YAML 1.2; write the number, or quote the string",
                            node.start_mark)
        return super().construct_yaml_float(node)

    def flatten_mapping(self, node):
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise Ambiguous("a merge key (<<) exists in YAML 1.1 only; write the keys "
                                "out (a sweep's base: and set: share a scenario)",
                                key_node.start_mark)
        return super().flatten_mapping(node)

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise DuplicateKey(str(key), seen[key], line)
                seen[key] = line
            except TypeError:  # an unhashable key: the base class reports it
                continue
        return super().construct_mapping(node, deep=deep)


_Loader.add_constructor("tag:yaml.org,2002:bool", _Loader.construct_yaml_bool)
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_constructor("tag:yaml.org,2002:float", _Loader.construct_yaml_float)
_Loader.add_constructor("tag:pumactl,2026:octal-1.2", _Loader.construct_yaml_octal_1_2)
_Loader.add_implicit_resolver("tag:pumactl,2026:octal-1.2", re.compile(r"^[-+]?0o[0-7]+$"),
                              list("-+0"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$""", re.X),
    list("-+0123456789"),
)


def yaml_load(text: str):
    """Parse YAML text the way scenario files are parsed.

    Raises
    ------
    yaml.YAMLError
        Malformed YAML, a duplicate key (:class:`DuplicateKey`), nesting deeper than
        the parser can follow, or a document that expands (through aliases) to more
        than :data:`MAX_VALUES` values.
    """
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except RecursionError:
        raise yaml.YAMLError("nested deeper than the parser can follow") from None
    count_values(data)
    return data


def count_values(data: Any, limit: int = MAX_VALUES) -> int:
    """The number of values in ``data`` with shared (aliased) parts counted each time
    they appear, which is what a copy or a validation walks; stops past ``limit``.

    Raises
    ------
    yaml.YAMLError
        When the count passes ``limit`` (an alias "bomb" or a huge document).
    """
    count, stack = 0, [data]
    while stack:  # iterative: a deep document must not hit the recursion limit here
        node = stack.pop()
        count += 1
        if count > limit:
            raise yaml.YAMLError(f"the document expands to more than {limit:,} values "
                                 "(nested YAML aliases?); that is not a pumactl config")
        if isinstance(node, dict):
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return count


def parse_override(text: str, source: str = "--set") -> tuple[str, Any]:
    """``"controller.K=300"`` -> ``("controller.K", 300)``; the value is read as YAML."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    where = f"{source} (--set {shown(text)})"
    if not sep or not key:
        raise ConfigError(where, "", "expected KEY=VALUE, e.g. controller.K=300")
    if any(not part.strip() for part in key.split(".")):
        raise ConfigError(where, "", f"the key {shown(key)!r} has an empty part between "
                          "its dots; expected a dotted key such as controller.K")
    try:
        value = yaml_load(raw) if raw.strip() else None
    except yaml.YAMLError as err:
        raise ConfigError(where, key, f"value is not valid YAML: {_yaml_problem(err)}") from None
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


def lookup(data: dict, key: str) -> Any:
    """The value at dotted ``key`` in nested ``data`` (``None`` where the path ends):
    the read that :func:`apply_override` writes."""
    node: Any = data
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def read_yaml(path: Path) -> dict:
    """Read a YAML mapping from ``path``, or raise ConfigError naming the file."""
    source = str(path)
    if not path.exists():
        raise ConfigError(source, "", "no such file")
    if not path.is_file():
        raise ConfigError(source, "", "not a file")
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(source, "", f"{size / 2**20:,.1f} MiB; a config file is at "
                              f"most {MAX_FILE_BYTES // 2**20} MiB")
        data = yaml_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(source, "", "not a UTF-8 text file") from None
    except OSError as err:
        raise ConfigError(source, "", f"cannot read it: {err.strerror or err}") from None
    except DuplicateKey as err:
        raise ConfigError(source, err.key, f"duplicate key (lines {err.first} and "
                          f"{err.second}); YAML would keep only the last") from None
    except Ambiguous as err:
        raise ConfigError(source, "", _yaml_problem(err)) from None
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


