"""The typed schema: pydantic v2 dataclasses, their converters, docs, JSON Schema, batch keys.

The scenario schema (:mod:`pumactl.spec.scenario`) is written as frozen pydantic
dataclasses (:func:`schema`, :class:`Schema`) whose type hints say what each key
accepts. pydantic builds them (``extra="forbid"``, ``type``-discriminated unions
through :func:`tagged`, defaults); each field's value goes through this module's
converters (scalar-or-three broadcasting, finite numbers, no silent coercion of
``"3"`` or ``true`` into numbers) and its ``check``, and a failure is one
:class:`~pumactl.spec.errors.ConfigError` naming the key path and the problem.

Supported field types: ``float``, ``int``, ``bool``, ``str``, ``Literal[...]``,
:data:`Joint3` (a scalar or 3 per-joint floats), :data:`JointFlags` (a bool or
3 per-joint bools), ``dict[str, float]``, ``X | None``, ``str | dict[str, float]``,
nested dataclasses, and unions of dataclasses told apart by a ``type`` field.
Unknown keys are rejected. Floats must be finite. A field's ``check`` (from
:func:`option`) adds a constraint such as positivity.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import json
import math
import types
import typing
import warnings
from collections.abc import Callable, Mapping
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    ConfigDict,
    Discriminator,
    PlainValidator,
    Tag,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic_core import ArgsKwargs

from pumactl.spec.errors import ConfigError, FieldError

Joint3 = tuple[float, ...]  # per joint: 3 for the paper's arm, n for an arm's
JointFlags = tuple[bool, ...]
# The joints of the scenario being built (plant.arm's, else the paper's 3): what a
# per-joint value must have, what a scalar broadcasts to, and what a per-joint default
# written for 3 joints extends to (:func:`joints`)
_JOINTS: contextvars.ContextVar[int] = contextvars.ContextVar("joints", default=3)


@contextlib.contextmanager
def joints(n: int):
    """Build schema objects for an arm of ``n`` joints inside the block."""
    token = _JOINTS.set(int(n))
    try:
        yield
    finally:
        _JOINTS.reset(token)


def resized(default: tuple, n: int) -> tuple:
    """A per-joint default written for the paper's 3 joints, for ``n``: a uniform one
    broadcasts, another keeps its values and extends with its last (the paper's lambda
    (3, 6, 6) is (3, 6, 6, 6, 6, 6) for six joints)."""
    if len(default) == n:
        return default
    if len(default) > n:
        return default[:n]
    return (*default, *(default[-1],) * (n - len(default)))

Check = Callable[[Any], str | None]


# How a field may differ between the members of one batch (one vectorised run):
SHARED = "shared"                  # the loop is made of it: every member has the same value
PER_RUN = "per_run"                # stacked along the batch axis (gains, seeds, constants)
PER_RUN_IF_SET = "per_run_if_set"  # per run, but null or not is shared (torque_limit)
_BATCH = (SHARED, PER_RUN, PER_RUN_IF_SET)


def option(default: Any, *, check: Check | None = None, doc: str = "",
           batch: str = SHARED, was: str | None = None, quiet: bool = False) -> Any:
    """A dataclass field with a default, an optional constraint and a one-line doc.

    ``batch`` says whether the field may differ within a batch (:func:`batch_key`).
    The default, ``"shared"``, is the safe one: a field nobody marked can only
    keep runs out of one batch, never put runs together that must not be.
    ``was`` is the field's former YAML key: still read, with a
    :class:`DeprecatedKey` warning that names the new one. A ``quiet`` field is left
    out of the resolved config (and so of its hash) while it holds its default: a key
    added later does not change what a config that does not use it resolves to.
    """
    if batch not in _BATCH:
        raise ValueError(f"batch must be one of {_BATCH}, got {batch!r}")  # a schema bug
    meta = {"check": check, "doc": doc, "batch": batch, "was": was, "quiet": quiet}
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


def between(low: float, high: float) -> Check:
    """``low <= value <= high`` for every value: a bound that keeps a run affordable."""
    def check(value: Any) -> str | None:
        if value is not None and any(not low <= v <= high for v in _each(value)):
            return f"must be from {low:g} to {high:g}, got {_show(value)}"
        return None
    check.json = {"minimum": low, "maximum": high}
    return check


# --- the pydantic v2 models ---------------------------------------------------------
# Every schema class is a frozen pydantic dataclass deriving from Schema: pydantic
# builds the instances (nesting, defaults, unknown keys forbidden, the ``type``
# discriminated unions), and the validators below convert and check each value
# with this module's converters, so that every message names the key path and
# the problem in the project's words.
_CONFIG = ConfigDict(extra="forbid")  # frozen: set on each dataclass
_HINTS: dict[type, dict[str, Any]] = {}
_ADAPTERS: dict[type, TypeAdapter] = {}


def schema(cls: type) -> type:
    """Class decorator: ``cls`` (a subclass of :class:`Schema`) as a frozen pydantic
    dataclass of the schema."""
    return pydantic_dataclass(cls, frozen=True, config=_CONFIG)


def tagged(*variants: type) -> Any:
    """A union of schema classes told apart by their ``type`` field (pydantic's
    discriminated union); a mapping without ``type`` is the first variant."""
    tags = [tag_of(v) for v in variants]
    return Annotated[Union[tuple(Annotated[v, Tag(t)] for v, t in  # noqa: UP007
                                 zip(variants, tags, strict=True))],
                     Discriminator(lambda value: _discriminate(value, tags[0]))]


# base class -> its registered variants (see registered())
_REGISTERED: dict[type, Callable[[], tuple[type, ...]]] = {}


def registered(base: type, variants: Callable[[], tuple[type, ...]]) -> Any:
    """A ``type``-tagged union whose variants are registered at run time: the subclasses of
    ``base`` that ``variants()`` lists, the default (a mapping without ``type``) first.

    The controller types are one (:mod:`pumactl.spec.registry`): a plugin's spec class
    is read, checked, described and given a JSON Schema as a built-in one is, and the
    variants are asked for only when a value is read, once the plugins are loaded.
    """
    _REGISTERED[base] = variants

    def validate(value: Any) -> Any:
        options = variants()
        if isinstance(value, options):
            return value
        # a mapping from _prepare_section, which refused an unknown "type" (null is {}: the
        # default variant)
        tag = value.get("type", tag_of(options[0]))
        cls = next(o for o in options if tag_of(o) == tag)
        try:
            return _adapter(cls).validate_python(value)
        except ValidationError as err:
            inner, problem = _first_problem(cls, err)
            raise FieldError(inner, problem) from None

    return Annotated[base, PlainValidator(validate)]


def _discriminate(value: Any, default: str) -> str | None:
    if isinstance(value, Mapping):
        return value.get("type", default)
    return getattr(value, "type", None)


def tag_of(cls: type) -> str:
    """The ``type`` tag of a variant of a tagged union (its ``type: Literal[...]``)."""
    return get_args(_hints(cls)["type"])[0]


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _dataclass_options(tp: Any) -> list[type]:
    """The schema classes a field's type admits (a section, an optional section, the
    variants of a tagged union, registered or not), or none for a plain value."""
    if tp in _REGISTERED:
        return list(_REGISTERED[tp]())
    if dataclasses.is_dataclass(tp):
        return [tp]
    if get_origin(tp) in (Union, types.UnionType):
        return [a for a in get_args(tp) if dataclasses.is_dataclass(a)]
    return []


class DeprecatedKey(UserWarning):
    """A YAML key read under its former name: it still works; the message names the new
    one. The CLI prints it as one ``warning:`` line."""

    def __init__(self, old: str, new: str, where: str | None = None,
                 new_path: str | None = None) -> None:
        super().__init__(f"{where or old}: deprecated key, now {new_path or new} (the old name "
                         "still works)")
        self.old, self.new = old, new


@pydantic_dataclass(frozen=True, config=_CONFIG)
class Schema:
    """Base of every schema class: YAML spellings, unknown keys, plugin sections, and
    each field's conversion and check, with one-line typed errors (:class:`FieldError`)."""

    @model_validator(mode="before")
    @classmethod
    def _from_yaml(cls, data: Any) -> Any:
        if isinstance(data, ArgsKwargs):  # built in code, with field names
            return data
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise FieldError("", f"expected a mapping of keys, got {_describe(data)}")
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init and f.name != "extensions"}
        aliases = {_yaml_key(f): name for name, f in fields.items()}
        former = {f.metadata["was"]: name for name, f in fields.items()
                  if f.metadata.get("was")}
        extensions = extension_sections(cls)
        out: dict[str, Any] = {}
        for key, value in data.items():
            if isinstance(key, str) and key in extensions and key not in aliases:
                continue
            if isinstance(key, str) and key in former and key not in aliases:
                new = _yaml_key(fields[former[key]])
                if new in data:
                    raise FieldError(key, f"the former name of {new!r}; give only {new!r}")
                warnings.warn(DeprecatedKey(key, new), stacklevel=2)
                out[former[key]] = value
                continue
            if not isinstance(key, str) or key not in aliases:
                known = ", ".join(sorted([*aliases, *extensions]))
                raise FieldError(str(key), f"unknown key (known keys here: {known})")
            out[aliases[key]] = value
        if extensions:
            out["extensions"] = {key: _build_section(section_cls, data.get(key), key)
                                 for key, section_cls in extensions.items()}
        n = _JOINTS.get()
        if n != 3:  # the per-joint defaults not given, for this arm's joints
            hints = _hints(cls)
            for name, f in fields.items():
                if name in out:
                    continue
                if _dataclass_options(hints[name]) and f.default_factory is not \
                        dataclasses.MISSING:
                    out[name] = {}  # a default section: built here, with its defaults resized
                elif dataclasses.is_dataclass(f.default):  # a default variant of a union
                    tag = getattr(f.default, "type", None)
                    out[name] = {"type": tag} if tag else {}
                elif hints[name] in (Joint3, Joint3 | None, JointFlags) and \
                        isinstance(f.default, tuple):
                    out[name] = resized(f.default, n)
        return out

    @field_validator("*", mode="before")
    @classmethod
    def _convert_field(cls, value: Any, info: ValidationInfo) -> Any:
        if info.field_name == "extensions":
            return value
        tp = _hints(cls)[info.field_name]
        options = _dataclass_options(tp)
        try:
            if options:
                return _prepare_section(tp, options, value)
            return _convert(tp, value, "")
        except _Invalid as err:
            raise FieldError(err.key, err.problem) from None

    @field_validator("*", mode="after")
    @classmethod
    def _check_field(cls, value: Any, info: ValidationInfo) -> Any:
        check = cls.__dataclass_fields__[info.field_name].metadata.get("check")
        problem = check(value) if check is not None else None
        if problem:
            raise FieldError("", problem)
        return value


def _prepare_section(tp: Any, options: list[type], value: Any) -> Any:
    """A section's raw value, ready for pydantic: null is the defaults (``{}``) unless
    the field itself is optional; a tagged union's mapping gets its ``type``."""
    nullable = get_origin(tp) in (Union, types.UnionType) and type(None) in get_args(tp)
    if value is None:
        return None if nullable else {}
    if isinstance(value, tuple(options)) or len(options) == 1:
        return value
    return _tagged(tuple(options), value)


def _build_section(cls: type, value: Any, key: str) -> Any:
    """A plugin section, validated on its own; errors carry the section's key."""
    try:
        return _adapter(cls).validate_python({} if value is None else value)
    except ValidationError as err:
        inner, problem = _first_problem(cls, err)
        raise FieldError(_join(key, inner), problem) from None


def _adapter(cls: type) -> TypeAdapter:
    if cls not in _ADAPTERS:
        _ADAPTERS[cls] = TypeAdapter(cls)
    return _ADAPTERS[cls]


class _Invalid(Exception):
    """Raised by a converter with a key relative to the value it converts."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(problem)
        self.key, self.problem = key, problem


def build(cls: type, data: Any, source: str) -> Any:
    """Build schema class ``cls`` from YAML data, or raise ConfigError naming ``source``.

    A key given under its former name is read, and warned of once per key as a
    :class:`DeprecatedKey` that names ``source`` and the key's full path.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DeprecatedKey)
        try:
            built = _adapter(cls).validate_python({} if data is None else data)
        except ValidationError as err:
            key, problem = _first_problem(cls, err)
            raise ConfigError(source, key, problem) from None
    seen = set()
    for w in caught:
        if isinstance(w.message, DeprecatedKey):
            old, new = w.message.old, w.message.new
            where = _key_path(data, old) or old
            if where not in seen:
                seen.add(where)
                prefix = where[: -len(old)]
                warnings.warn(DeprecatedKey(old, new, f"{source}: {where}", prefix + new),
                              stacklevel=2)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return built


def _key_path(data: Any, key: str, path: str = "") -> str | None:
    """The dotted path of the first mapping key ``key`` in ``data``, depth first."""
    if isinstance(data, Mapping):
        for k, v in data.items():
            here = f"{path}.{k}" if path else str(k)
            if k == key:
                return here
            found = _key_path(v, key, here)
            if found:
                return found
    return None


def _first_problem(cls: type, err: ValidationError) -> tuple[str, str]:
    """The first error of a pydantic ValidationError as (YAML key path, problem).

    pydantic's ``loc`` names fields (``lambda_``) and, inside a tagged union, the
    variant's tag; the path walks the schema to spell keys as in YAML and to drop
    the tags. A :class:`FieldError` raised by our validators adds its own key.
    """
    e = err.errors(include_url=False)[0]
    loc, path, cur, i = list(e["loc"]), "", cls, 0
    while i < len(loc):
        element = loc[i]
        i += 1
        if isinstance(element, int) or cur is None:
            path = _join(path, f"[{element}]" if isinstance(element, int) else str(element))
            continue
        f = cur.__dataclass_fields__.get(element)
        path = _join(path, _yaml_key(f) if f is not None else str(element))
        tp = _hints(cur).get(element)
        options = _dataclass_options(tp) if tp is not None else []
        if len(options) > 1 and i < len(loc):  # a tagged union: the next element is the tag
            tag = loc[i]
            i += 1
            cur = next((o for o in options if tag_of(o) == tag), None)
        else:
            cur = options[0] if options else None
    error = (e.get("ctx") or {}).get("error")
    if isinstance(error, FieldError):
        return _join(path, error.key), error.problem
    if e["type"] in ("unexpected_keyword_argument", "extra_forbidden"):
        return path, "unknown key"
    return path, e["msg"]


def _join(path: str, key: str) -> str:
    if not key:
        return path
    if not path or key.startswith("["):
        return f"{path}{key}"
    return f"{path}.{key}"


def extension_sections(cls: type) -> dict[str, type]:
    """The plugin sections a schema class takes besides its own fields (see
    :mod:`pumactl.spec.registry`): ``cls.__extensions__()``, or none."""
    hook = getattr(cls, "__extensions__", None)
    return dict(hook()) if hook is not None else {}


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
    if isinstance(tp, type) and issubclass(tp, Schema):  # a section inside a mapping
        try:
            return _adapter(tp).validate_python({} if value is None else value)
        except ValidationError as err:
            inner, problem = _first_problem(tp, err)
            raise _Invalid(_join(path, inner), problem) from None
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
    if str in options and isinstance(value, str):
        return value
    rest = [o for o in options if o is not str]
    if len(rest) == 1:
        return _convert(rest[0], value, path)
    raise TypeError(f"schema union {options!r} at {path} is not supported")


def _tagged(options: tuple, value: Any, path: str = "") -> dict:
    """A tagged union's raw mapping with its ``type`` (the first variant's when absent);
    a key of another variant, or an unknown ``type``, is refused here, by name."""
    tags = {tag_of(o): o for o in options}
    if not isinstance(value, Mapping):
        raise _Invalid(path, f"expected a mapping with a 'type' key, got {_describe(value)}")
    tag = value.get("type", next(iter(tags)))
    if not isinstance(tag, str) or tag not in tags:  # (a list is not even hashable)
        choices = ", ".join(map(repr, tags))
        raise _Invalid(_join(path, "type"), f"must be one of {choices}, got {tag!r}")
    own = _keys(tags[tag])
    for key in value:
        owners = [t for t, o in tags.items() if t != tag and key in _keys(o)]
        if key not in own and owners:
            raise _Invalid(_join(path, str(key)),
                           f"is not a key of type {tag!r} (it belongs to {', '.join(owners)})")
    return {**value, "type": tag}


def _keys(cls: type) -> set[str]:
    return {_yaml_key(f) for f in dataclasses.fields(cls)}


def _float(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _Invalid(path, f"expected a number, got {_describe(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond every float, e.g. 10**1000
        raise _Invalid(path, f"must be a finite number, got an integer of "
                             f"{len(str(abs(value)))} digits") from None
    if not math.isfinite(number):
        raise _Invalid(path, f"must be a finite number, got {value}")
    return number


def _joint3(value: Any, path: str) -> Joint3:
    n = _JOINTS.get()
    if isinstance(value, list | tuple):
        if len(value) != n:
            raise _Invalid(path, f"expected a scalar or {n} per-joint values"
                           + ("" if n == 3 else f" (the arm has {n} joint"
                              + ("s)" if n > 1 else ")"))
                           + f", got {len(value)} values")
        return tuple(_float(v, f"{path}[{i}]") for i, v in enumerate(value))
    x = _float(value, path)
    return (x,) * n


def _joint_flags(value: Any, path: str) -> JointFlags:
    n = _JOINTS.get()
    if isinstance(value, bool):
        return (value,) * n
    if isinstance(value, list | tuple) and len(value) == n and all(
        isinstance(v, bool) for v in value
    ):
        return tuple(value)
    raise _Invalid(path, f"expected true/false or {n} per-joint true/false values, "
                   f"got {value!r}")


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
        plain = {_yaml_key(f): to_plain(getattr(instance, f.name)) for f in fields
                 if not (f.metadata.get("quiet") and getattr(instance, f.name) == _default(f))}
        for key, value in (getattr(instance, "extensions", None) or {}).items():
            plain[key] = to_plain(value)
        return plain
    if isinstance(instance, tuple | list):
        return [to_plain(v) for v in instance]
    if isinstance(instance, dict):
        return {k: to_plain(v) for k, v in instance.items()}
    return instance


def _default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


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
        if dataclasses.is_dataclass(tp) and tp not in _REGISTERED:
            rows.extend(describe_schema(tp, key))
            continue
        if get_origin(tp) is dict and dataclasses.is_dataclass(get_args(tp)[1]):
            rows.append((key, "mapping of key to section", "{}", f.metadata.get("doc", "")))
            rows.extend(describe_schema(get_args(tp)[1], _join(key, "<key>")))
            continue
        variants = _dataclass_options(tp)  # of a union, registered or not
        if len(variants) == 1 and tp not in _REGISTERED:  # optional: null, or these keys
            rows.extend((k, t, d, f"(optional section) {doc}")
                        for k, t, d, doc in describe_schema(variants[0], key))
            continue
        if variants:
            tags = [tag_of(v) for v in variants]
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
        return "float or [3 floats] (one per joint of plant.arm)"
    if tp == JointFlags:
        return "bool or [3 bools] (one per joint of plant.arm)"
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
    Plugin sections count as shared. The key is kept on the (frozen) instance: a sweep
    asks for it several times per run, and it cost 0.35 ms a time.
    """
    cached = getattr(instance, "__dict__", {}).get(_KEY_ATTRIBUTE)
    if cached is not None:
        return cached
    key = json.dumps(_shared(instance), sort_keys=True, separators=(",", ":"))
    if hasattr(instance, "__dict__"):
        object.__setattr__(instance, _KEY_ATTRIBUTE, key)  # frozen: no field changes
    return key


_KEY_ATTRIBUTE = "_pumactl_batch_key"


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
        if f.metadata.get("was"):
            props[f.metadata["was"]] = {**prop, "deprecated": True,
                                        "description": f"former name of {_yaml_key(f)}"}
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
        # 3 values for the paper's arm, one per joint for an arm's (plant.arm)
        return {"anyOf": [number, {"type": "array", "items": number, "minItems": 1}]}
    if tp == JointFlags:
        flag = {"type": "boolean"}
        return {"anyOf": [flag, {"type": "array", "items": flag, "minItems": 1}]}
    if origin is tuple:
        n = len(get_args(tp))
        return {"type": "array", "items": number, "minItems": n, "maxItems": n}
    if origin is list:
        return {"type": "array", "items": _type_schema(get_args(tp)[0])}
    if origin is dict:
        return {"type": "object", "additionalProperties": _type_schema(get_args(tp)[1], check)}
    if origin is Literal:
        return {"enum": list(get_args(tp))}
    if tp in _REGISTERED:
        return {"anyOf": [_variant_schema(v, i == 0)
                          for i, v in enumerate(_dataclass_options(tp))]}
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
