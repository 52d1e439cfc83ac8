"""A small typed-schema loader: plain YAML data -> frozen dataclasses.

The scenario schema (:mod:`pumactl.spec.scenario`) is written as frozen dataclasses
whose type hints say what each key accepts. This module walks such a class and
a nested ``dict`` together and either builds the instance or raises
:class:`~pumactl.errors.ConfigError` naming the key path and the problem.

Supported field types: ``float``, ``int``, ``bool``, ``str``, ``Literal[...]``,
:data:`Joint3` (a scalar or 3 per-joint floats), :data:`JointFlags` (a bool or
3 per-joint bools), ``dict[str, float]``, ``X | None``, ``str | dict[str, float]``,
nested dataclasses, and unions of dataclasses told apart by a ``type`` field.
Unknown keys are rejected. Floats must be finite. A field's ``check`` (from
:func:`option`) adds a constraint such as positivity.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any, Literal, Union, get_args, get_origin

from pumactl.spec.errors import ConfigError, FieldError

Joint3 = tuple[float, float, float]
JointFlags = tuple[bool, bool, bool]

Check = Callable[[Any], str | None]


# How a field may differ between the members of one batch (one vectorised run):
SHARED = "shared"                  # the loop is made of it: every member has the same value
PER_RUN = "per_run"                # stacked along the batch axis (gains, seeds, constants)
PER_RUN_IF_SET = "per_run_if_set"  # per run, but null or not is shared (torque_limit)
_BATCH = (SHARED, PER_RUN, PER_RUN_IF_SET)


def option(default: Any, *, check: Check | None = None, doc: str = "",
           batch: str = SHARED) -> Any:
    """A dataclass field with a default, an optional constraint and a one-line doc.

    ``batch`` says whether the field may differ within a batch (:func:`batch_key`).
    The default, ``"shared"``, is the safe one: a field nobody marked can only
    keep runs out of one batch, never put runs together that must not be.
    """
    if batch not in _BATCH:
        raise ValueError(f"batch must be one of {_BATCH}, got {batch!r}")  # a schema bug
    meta = {"check": check, "doc": doc, "batch": batch}
    if isinstance(default, dict | list):
        def factory() -> Any:
            return type(default)(default)
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def section(cls: type, *, batch: str = SHARED) -> Any:
    """A nested-dataclass field defaulting to ``cls()`` (``batch`` as for :func:`option`:
    ``per_run`` for a section whose every key may differ within a batch)."""
    return dataclasses.field(default_factory=cls,
                             metadata={"check": None, "doc": "", "batch": batch})


# --- constraints ------------------------------------------------------------------
def _each(value: Any) -> tuple:
    return value if isinstance(value, tuple) else (value,)


# A check may carry ``json``: the JSON Schema keywords it implies for each number.
def positive(value: Any) -> str | None:
    if value is not None and any(v <= 0 for v in _each(value)):
        return f"must be positive, got {_show(value)}"
    return None


def nonnegative(value: Any) -> str | None:
    if value is not None and any(v < 0 for v in _each(value)):
        return f"must be zero or positive, got {_show(value)}"
    return None


positive.json = {"exclusiveMinimum": 0}
nonnegative.json = {"minimum": 0}


def at_least(bound: float) -> Check:
    def check(value: Any) -> str | None:
        if value is not None and any(v < bound for v in _each(value)):
            return f"must be at least {bound}, got {_show(value)}"
        return None
    check.json = {"minimum": bound}
    return check


# --- loader -----------------------------------------------------------------------
class _Invalid(Exception):
    """Raised inside the walk with a key path; converted to ConfigError at the top."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(problem)
        self.key, self.problem = key, problem


def build(cls: type, data: Any, source: str) -> Any:
    """Build dataclass ``cls`` from YAML data, or raise ConfigError naming ``source``."""
    try:
        return _build_dataclass(cls, {} if data is None else data, "")
    except _Invalid as err:
        raise ConfigError(source, err.key, err.problem) from None


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def extension_sections(cls: type) -> dict[str, type]:
    """The plugin sections a schema class takes besides its own fields (see
    :mod:`pumactl.spec.registry`): ``cls.__extensions__()``, or none."""
    hook = getattr(cls, "__extensions__", None)
    return dict(hook()) if hook is not None else {}


def _build_dataclass(cls: type, data: Any, path: str) -> Any:
    if not isinstance(data, Mapping):
        raise _Invalid(path, f"expected a mapping of keys, got {_describe(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name != "extensions"}
    aliases = {_yaml_key(f): name for name, f in fields.items()}
    extensions = extension_sections(cls)
    sections = {}
    kwargs = {}
    for key, value in data.items():
        if isinstance(key, str) and key in extensions and key not in aliases:
            sections[key] = _build_dataclass(extensions[key], {} if value is None else value,
                                             _join(path, key))
            continue
        if not isinstance(key, str) or key not in aliases:
            known = ", ".join(sorted([*aliases, *extensions]))
            raise _Invalid(_join(path, str(key)), f"unknown key (known keys here: {known})")
        name = aliases[key]
        field = fields[name]
        kp = _join(path, key)
        converted = _convert(hints[name], value, kp)
        check = field.metadata.get("check")
        if check is not None:
            problem = check(converted)
            if problem:
                raise _Invalid(kp, problem)
        kwargs[name] = converted
    if extensions:
        kwargs["extensions"] = {key: sections.get(key) or section_cls()
                                for key, section_cls in extensions.items()}
    try:
        instance = cls(**kwargs)
    except FieldError as err:  # cross-field checks: a key relative to this section
        raise _Invalid(_join(path, err.key), err.problem) from None
    return instance


def _yaml_key(field: dataclasses.Field) -> str:
    """YAML spelling of a field: ``lambda_`` is written ``lambda``."""
    return field.name.rstrip("_")


def _convert(tp: Any, value: Any, path: str) -> Any:
    origin = get_origin(tp)
    if tp is Any:  # checked later by whatever consumes it (e.g. a scenario key)
        return value
    if origin is list:
        if not isinstance(value, list):
            raise _Invalid(path, f"expected a list, got {_describe(value)}")
        return [_convert(get_args(tp)[0], v, f"{path}[{i}]") for i, v in enumerate(value)]
    if tp == Joint3:
        return _joint3(value, path)
    if tp == JointFlags:
        return _joint_flags(value, path)
    if origin is tuple and all(a is float for a in get_args(tp)):
        n = len(get_args(tp))
        if not isinstance(value, list | tuple) or len(value) != n:
            raise _Invalid(path, f"expected a list of {n} numbers, got {_describe(value)}")
        return tuple(_float(v, f"{path}[{i}]") for i, v in enumerate(value))
    if origin in (Union, types.UnionType):
        return _convert_union(get_args(tp), value, path)
    if origin is Literal:
        choices = get_args(tp)
        if value not in choices:
            raise _Invalid(path, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value
    if origin is dict:
        if not isinstance(value, Mapping):
            raise _Invalid(path, f"expected a mapping, got {_describe(value)}")
        return {str(k): _convert(get_args(tp)[1], v, _join(path, str(k)))
                for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return _build_dataclass(tp, {} if value is None else value, path)
    if tp is float:
        return _float(value, path)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(path, f"expected an integer, got {_describe(value)}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise _Invalid(path, f"expected true or false, got {_describe(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise _Invalid(path, f"expected a string, got {_describe(value)}")
        return value
    raise TypeError(f"schema type {tp!r} at {path} is not supported")  # a bug, not input


def _convert_union(options: tuple, value: Any, path: str) -> Any:
    if value is None and type(None) in options:
        return None
    options = tuple(o for o in options if o is not type(None))
    if len(options) == 1:
        return _convert(options[0], value, path)
    if all(dataclasses.is_dataclass(o) for o in options):
        return _tagged(options, value, path)
    if str in options and isinstance(value, str):
        return value
    rest = [o for o in options if o is not str]
    if len(rest) == 1:
        return _convert(rest[0], value, path)
    raise TypeError(f"schema union {options!r} at {path} is not supported")


def _tagged(options: tuple, value: Any, path: str) -> Any:
    """A union of dataclasses, chosen by the mapping's ``type`` key."""
    tags = {get_args(typing.get_type_hints(o)["type"])[0]: o for o in options}
    if not isinstance(value, Mapping):
        raise _Invalid(path, f"expected a mapping with a 'type' key, got {_describe(value)}")
    tag = value.get("type", next(iter(tags)))
    if tag not in tags:
        choices = ", ".join(map(repr, tags))
        raise _Invalid(_join(path, "type"), f"must be one of {choices}, got {tag!r}")
    own = _keys(tags[tag])
    for key in value:
        owners = [t for t, o in tags.items() if t != tag and key in _keys(o)]
        if key not in own and owners:
            raise _Invalid(_join(path, str(key)),
                           f"is not a key of type {tag!r} (it belongs to {', '.join(owners)})")
    return _build_dataclass(tags[tag], {**value, "type": tag}, path)


def _keys(cls: type) -> set[str]:
    return {_yaml_key(f) for f in dataclasses.fields(cls)}


def _float(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _Invalid(path, f"expected a number, got {_describe(value)}")
    if not math.isfinite(value):
        raise _Invalid(path, f"must be a finite number, got {value}")
    return float(value)


def _joint3(value: Any, path: str) -> Joint3:
    if isinstance(value, list | tuple):
        if len(value) != 3:
            raise _Invalid(path,
                           f"expected a scalar or 3 per-joint values, got {len(value)} values")
        return tuple(_float(v, f"{path}[{i}]") for i, v in enumerate(value))
    x = _float(value, path)
    return (x, x, x)


def _joint_flags(value: Any, path: str) -> JointFlags:
    if isinstance(value, bool):
        return (value, value, value)
    if isinstance(value, list | tuple) and len(value) == 3 and all(
        isinstance(v, bool) for v in value
    ):
        return tuple(value)
    raise _Invalid(path, f"expected true/false or 3 per-joint true/false values, got {value!r}")


def _describe(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return f"{type(value).__name__} {value!r}"


def _show(value: Any) -> str:
    return str(list(value)) if isinstance(value, tuple) else repr(value)


def to_plain(instance: Any) -> Any:
    """Dataclass instance -> plain dicts and lists, with YAML key spellings."""
    if dataclasses.is_dataclass(instance):
        # "type" first: it says how to read the rest of the section.
        fields = sorted((f for f in dataclasses.fields(instance) if f.name != "extensions"),
                        key=lambda f: f.name != "type")
        plain = {_yaml_key(f): to_plain(getattr(instance, f.name)) for f in fields}
        for key, value in (getattr(instance, "extensions", None) or {}).items():
            plain[key] = to_plain(value)
        return plain
    if isinstance(instance, tuple | list):
        return [to_plain(v) for v in instance]
    if isinstance(instance, dict):
        return {k: to_plain(v) for k, v in instance.items()}
    return instance


def describe_schema(cls: type, prefix: str = "") -> list[tuple[str, str, str, str]]:
    """Rows of (key path, type, default, doc) for the documentation of ``cls``.

    A union of dataclasses (a ``type``-tagged section) lists every variant's keys,
    each doc starting with the variant, e.g. ``[boundary_layer]``.
    """
    rows = []
    hints = typing.get_type_hints(cls)
    for f in sorted((f for f in dataclasses.fields(cls) if f.name != "extensions"),
                    key=lambda f: f.name != "type"):
        key = _join(prefix, _yaml_key(f))
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            rows.extend(describe_schema(tp, key))
            continue
        variants = [a for a in get_args(tp) if dataclasses.is_dataclass(a)]
        if len(variants) == 1:  # an optional section: null, or these keys
            rows.extend((k, t, d, f"(optional section) {doc}")
                        for k, t, d, doc in describe_schema(variants[0], key))
            continue
        if variants and get_origin(tp) in (Union, types.UnionType):
            tags = [get_args(typing.get_type_hints(v)["type"])[0] for v in variants]
            rows.append((f"{key}.type", " | ".join(tags), json.dumps(tags[0]),
                         "selects the variant"))
            # The same key with the same meaning in several variants is one row.
            merged: dict[tuple[str, str, str, str], list[str]] = {}
            for tag, variant in zip(tags, variants, strict=True):
                for sub in describe_schema(variant, key):
                    if not sub[0].endswith(".type"):
                        merged.setdefault(sub, []).append(tag)
            for (k, t, d, doc), owners in merged.items():
                rows.append((k, t, d, f"[{', '.join(owners)}] {doc}".rstrip()))
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            default = "(required)"
        choices = getattr(f.metadata.get("check"), "choices", None)
        type_name = " | ".join(choices()) if choices else _type_name(tp)
        rows.append((key, type_name, json.dumps(to_plain(default)), f.metadata.get("doc", "")))
    for key, section_cls in extension_sections(cls).items():  # plugin sections last
        rows.extend(describe_schema(section_cls, _join(prefix, key)))
    return rows


def _type_name(tp: Any) -> str:
    if tp is Any:
        return "any"
    if get_origin(tp) is list:
        return f"list of {_type_name(get_args(tp)[0])}"
    if get_origin(tp) is dict:
        return f"mapping of key to {_type_name(get_args(tp)[1])}"
    if tp == Joint3:
        return "float or [3 floats]"
    if tp == JointFlags:
        return "bool or [3 bools]"
    if get_origin(tp) is tuple:
        return f"[{len(get_args(tp))} floats]"
    if get_origin(tp) is Literal:
        return " | ".join(map(str, get_args(tp)))
    if get_origin(tp) in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in get_args(tp))
    return getattr(tp, "__name__", str(tp)).replace("NoneType", "null")


# --- batch keys -----------------------------------------------------------------------
def batch_key(instance: Any) -> str:
    """What members of one batch must share, as text: every field not marked ``per_run``.

    Read from the fields' ``batch`` metadata (see :func:`option`), so that a new
    field is shared, and so splits batches, until someone marks it per run.
    Plugin sections count as shared.
    """
    return json.dumps(_shared(instance), sort_keys=True, separators=(",", ":"))


def _shared(instance: Any) -> Any:
    if not dataclasses.is_dataclass(instance):
        return to_plain(instance)
    out = {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        mode = f.metadata.get("batch", SHARED)
        if f.name == "extensions":
            out[f.name] = {k: _shared(v) for k, v in (value or {}).items()}
        elif mode == PER_RUN_IF_SET:
            out[f.name] = value is None
        elif mode == SHARED:
            out[f.name] = _shared(value)
    return out


# --- JSON Schema ------------------------------------------------------------------------
def json_schema(cls: type, title: str = "") -> dict:
    """The JSON Schema (draft 2020-12) of schema ``cls``: what an editor validates
    against and completes from. It accepts what the loader accepts, except the
    checks that need several fields at once."""
    out = {"$schema": "https://json-schema.org/draft/2020-12/schema", **_object_schema(cls)}
    if title:
        out["title"] = title
    return out


def _choices_schema(check: Check | None) -> dict | None:
    """A check with ``choices`` (values known only at run time, e.g. from plugins)."""
    choices = getattr(check, "choices", None)
    return {"enum": list(choices())} if choices else None


def _number_schema(check: Check | None) -> dict:
    return {"type": "number", **getattr(check, "json", {})}


def _object_schema(cls: type) -> dict:
    hints = typing.get_type_hints(cls)
    props: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name == "extensions":
            continue
        prop = (_choices_schema(f.metadata.get("check"))
                or _type_schema(hints[f.name], f.metadata.get("check")))
        doc = f.metadata.get("doc")
        if doc:
            prop["description"] = doc
        if f.default is not dataclasses.MISSING:
            prop["default"] = to_plain(f.default)
        props[_yaml_key(f)] = prop
    for key, section_cls in extension_sections(cls).items():
        props[key] = _object_schema(section_cls)
    schema: dict[str, Any] = {"type": "object", "properties": props,
                              "additionalProperties": False}
    if cls.__doc__ and not cls.__doc__.startswith(cls.__name__ + "("):
        schema["description"] = cls.__doc__.strip().splitlines()[0]
    return schema


def _type_schema(tp: Any, check: Check | None = None) -> dict:
    origin = get_origin(tp)
    number = _number_schema(check)
    if tp is Any:
        return {}
    if tp == Joint3:
        return {"anyOf": [number, {"type": "array", "items": number,
                                   "minItems": 3, "maxItems": 3}]}
    if tp == JointFlags:
        flag = {"type": "boolean"}
        return {"anyOf": [flag, {"type": "array", "items": flag, "minItems": 3,
                                 "maxItems": 3}]}
    if origin is tuple:
        n = len(get_args(tp))
        return {"type": "array", "items": number, "minItems": n, "maxItems": n}
    if origin is list:
        return {"type": "array", "items": _type_schema(get_args(tp)[0])}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(get_args(tp)[1], check)}
    if origin is Literal:
        return {"enum": list(get_args(tp))}
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        variants = [a for a in args if dataclasses.is_dataclass(a)]
        if len(variants) > 1:
            return {"anyOf": [_variant_schema(v, i == 0) for i, v in enumerate(variants)]}
        parts = [_type_schema(a, check) for a in args]
        if type(None) in get_args(tp):
            parts.append({"type": "null"})
        return parts[0] if len(parts) == 1 else {"anyOf": parts}
    if dataclasses.is_dataclass(tp):
        return _object_schema(tp)
    if tp is float:
        return number
    if tp is int:
        return {"type": "integer", **getattr(check, "json", {})}
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"type": "string"}
    raise TypeError(f"schema type {tp!r} has no JSON Schema")  # a bug, not input


def _variant_schema(cls: type, default: bool) -> dict:
    """One variant of a ``type``-tagged union; the default variant may omit ``type``."""
    schema = _object_schema(cls)
    tag = get_args(typing.get_type_hints(cls)["type"])[0]
    schema["properties"]["type"] = {"const": tag, "description": "selects the variant"}
    if not default:
        schema["required"] = ["type"]
    return schema
