"""Monte Carlo samples from one validated scenario: validate and hash only what varies.

The samples of one grid point (and zip row) differ only in their draws (a few leaves:
``seed``, ``plant.uncertainty.*``, ``sim.q0``). Building each sample's scenario from
scratch validated the whole scenario, serialised it for its hash and walked it for its
batch key: about 1.5 ms a run, 15 s of a 10,000-run sweep before any worker started.

:class:`SampleTemplate` builds the first sample in full (the reference path) and then,
per later sample:

- validates only the innermost sections that hold a drawn key (the same schema
  classes and checks as a full build), or a drawn top-level leaf through its field's
  conversion and check, and puts them into the template with ``dataclasses.replace``
  (so every enclosing section's own checks still run);
- hashes the resolved config from the template's JSON text, with those sections'
  JSON put in at their places: the same text, so the same run id, as a full
  ``config_hash``;
- keeps the template's batch key when the rebuilt sections' shared fields are the
  template's (drawn keys are per-run fields), and computes it again otherwise.

It is exact, not approximate: tests hold every run (scenario, run id, batch key) to
the full build. A sample whose draws the fast path cannot take (a drawn key inside a
union-typed section, say) or that fails a check goes through the full build, so
errors read the same.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import TypeAdapter

from pumactl.spec import Scenario, apply_override, from_dict
from pumactl.spec import schema as sch

_SENTINEL = "\x00pumactl-template-{}\x00"
_REMEMBERED = 256  # validated draws a template remembers (a constant draw repeats)


def _dump(plain: Any) -> str:
    """The canonical JSON of ``plain``, as :func:`pumactl.spec.config_hash` writes it."""
    if type(plain) is int:   # most drawn values (seeds): json.dumps gives str(int)
        return str(plain)
    return json.dumps(plain, sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class _Leaf:
    """A drawn key, resolved once: where it is and how a full build validates it."""

    key: str                    # the dotted YAML key
    path: tuple[str, ...]       # field names from the scenario down to the leaf
    tp: Any                     # the leaf field's type
    adapter: TypeAdapter        # pydantic's validator of that type (the schema's config)
    check: Callable | None      # the field's own check
    keyed: bool                 # no per-run field on its path: it may change the batch key
    first: Any                  # the template's value


class SampleTemplate:
    """Scenarios of one group's samples from its first one.

    Parameters
    ----------
    data : dict
        The group's resolved YAML data before the draws (base, set, grid/zip values).
    first : Scenario
        The first sample, built in full from ``data`` with its draws applied.
    first_draws : dict
        The first sample's draws (dotted key -> raw value); every sample draws these keys.
    where : str
        What an override error names the draws by (the spec and ``monte_carlo``).
    """

    def __init__(self, data: dict, first: Scenario, first_draws: dict[str, Any],
                 where: str = "monte_carlo") -> None:
        self.data, self.first, self.where = data, first, where
        self.keys = frozenset(first_draws)
        leaves = [_leaf(first, key) for key in sorted(self.keys)]
        self.ok = all(leaf is not None for leaf in leaves)
        if not self.ok:
            return
        self.leaves: list[_Leaf] = leaves
        # the resolved config's JSON with a sentinel at each drawn leaf, split there
        plain = sch.to_plain(first)
        for i, leaf in enumerate(leaves):
            node = plain
            parts = leaf.key.split(".")
            for part in parts[:-1]:
                node = node[part]
            node[parts[-1]] = _SENTINEL.format(i)
        pieces = re.split(r'"\\u0000pumactl-template-(\d+)\\u0000"', _dump(plain))
        self.text, self.order = pieces[::2], [int(k) for k in pieces[1::2]]
        self.key = sch.batch_key(first)
        self.first_raw = [first_draws[leaf.key] for leaf in leaves]
        self.first_dumps = [_dump(sch.to_plain(leaf.first)) for leaf in leaves]
        self._valid: dict = {}   # (leaf index, raw value) -> validated value

    def make(self, draws: dict[str, Any], source: str) -> Scenario:
        """The scenario with ``draws`` applied, its run id and batch key set: equal to
        ``from_dict`` of the data with the draws (falls back to it when needed)."""
        if not self.ok or draws.keys() != self.keys:
            return self._full(draws, source)
        dumps = list(self.first_dumps)
        tree: dict = {}
        keyed = False
        try:
            for i, leaf in enumerate(self.leaves):
                raw = draws[leaf.key]
                if raw == self.first_raw[i] and type(raw) is type(self.first_raw[i]):
                    continue   # the template's own value (a draw that is the same each time)
                value = self._validated(i, leaf, raw)
                dumps[i] = _dump(sch.to_plain(value))
                keyed = keyed or (leaf.keyed and value != leaf.first)
                node = tree
                for name in leaf.path[:-1]:
                    node = node.setdefault(name, {})
                node[leaf.path[-1]] = value
            scenario = _put(self.first, tree) if tree else _replace(self.first, {})
        except (sch.ConfigError, sch.FieldError, ValueError, TypeError):
            return self._full(draws, source)   # the full build says what is wrong
        text = [self.text[0]]
        for k, i in enumerate(self.order):
            text += [dumps[i], self.text[k + 1]]
        object.__setattr__(scenario, _RUN_ID,
                           hashlib.sha256("".join(text).encode()).hexdigest()[:16])
        if not keyed:
            object.__setattr__(scenario, sch._KEY_ATTRIBUTE, self.key)
        return scenario

    def _validated(self, i: int, leaf: _Leaf, raw: Any) -> Any:
        """``raw`` as a full build validates it: the schema's conversion, pydantic's
        validation of the field's type, the field's check (remembered for a hashable
        value that repeats, as a constant draw does; the first ``_REMEMBERED`` values
        only, so that a seed drawn anew per sample does not keep every one alive)."""
        try:
            return self._valid[i, raw]
        except (KeyError, TypeError):
            pass
        value = leaf.adapter.validate_python(sch._convert(leaf.tp, raw, ""))
        problem = leaf.check(value) if leaf.check is not None else None
        if problem:
            raise sch.FieldError(leaf.key, problem)
        if len(self._valid) < _REMEMBERED:
            try:
                self._valid[i, raw] = value
            except TypeError:   # not hashable (a list): validated every time
                pass
        return value

    def _full(self, draws: dict[str, Any], source: str) -> Scenario:
        return full_build(self.data, draws, self.where, source)


def full_build(data: dict, draws: dict[str, Any], where: str, source: str) -> Scenario:
    """The scenario of ``data`` with ``draws`` applied, validated in full (``where`` names
    the draws in an override's error, ``source`` the run in the scenario's)."""
    data = copy.deepcopy(data)
    for key, value in draws.items():
        apply_override(data, key, value, where)
    return from_dict(data, source)


def _leaf(first: Scenario, key: str) -> _Leaf | None:
    """The drawn ``key`` resolved, if it is a leaf field reached through plain sections
    (no union-typed or optional section, no plugin section on the way); else None: the
    fast path cannot take it."""
    obj: Any = first
    names: list[str] = []
    keyed = True
    parts = key.split(".")
    for i, part in enumerate(parts):
        cls = type(obj)
        f = _field(cls, part)
        if f is None or f.name == "extensions" or part in sch.extension_sections(cls):
            return None
        keyed = keyed and f.metadata.get("batch", sch.SHARED) != sch.PER_RUN
        tp = sch._hints(cls)[f.name]
        names.append(f.name)
        obj = getattr(obj, f.name)
        if i == len(parts) - 1:
            if sch._dataclass_options(tp):
                return None   # a section, not a leaf
            return _Leaf(key, tuple(names), tp, _leaf_adapter(tp), f.metadata.get("check"),
                         keyed, obj)
        if not (isinstance(tp, type) and dataclasses.is_dataclass(tp)):
            return None       # a union-typed (tagged) or optional section
    return None


def _put(obj: Any, tree: dict) -> Any:
    """``obj`` with the leaves of ``tree`` (field name -> subtree or validated value) put
    in, rebuilt at every level (:func:`_replace`: each section's own checks run)."""
    changes = {name: _put(getattr(obj, name), sub) if isinstance(sub, dict) else sub
               for name, sub in tree.items()}
    return _replace(obj, changes)


def _field(cls: type, key: str):
    """The dataclass field of ``cls`` spelt ``key`` in YAML (or None)."""
    fields = _FIELDS.get(cls)
    if fields is None:
        fields = _FIELDS[cls] = {sch._yaml_key(f): f for f in dataclasses.fields(cls)}
    return fields.get(key)


_FIELDS: dict[type, dict[str, Any]] = {}   # class -> YAML key -> field
_LEAF_ADAPTERS: dict[Any, TypeAdapter] = {}


def _leaf_adapter(tp: Any) -> TypeAdapter:
    """pydantic's validator of a leaf field's type, with the schema's configuration."""
    adapter = _LEAF_ADAPTERS.get(tp)
    if adapter is None:
        adapter = _LEAF_ADAPTERS[tp] = TypeAdapter(tp, config=sch._CONFIG)
    return adapter


_RUN_ID = "_pumactl_run_id"
_CACHED = (_RUN_ID, sch._KEY_ATTRIBUTE)
_CHECKS: dict[type, dict[str, Callable]] = {}   # class -> field name -> its check


def _replace(obj: Any, changes: dict[str, Any]) -> Any:
    """``dataclasses.replace(obj, **changes)`` for a validated schema object whose changed
    fields are validated already: the other fields are the template's own validated
    values, so the changed fields' checks and the class's ``__post_init__`` run again,
    not pydantic's validation of every field (most of a sample's cost)."""
    cls = type(obj)
    checks = _CHECKS.get(cls)
    if checks is None:
        checks = _CHECKS[cls] = {name: f.metadata["check"] for name, f in
                                 cls.__dataclass_fields__.items() if f.metadata.get("check")}
    for name, value in changes.items():   # the field's own check, as a full build runs it
        check = checks.get(name)
        problem = check(value) if check is not None else None
        if problem:
            raise sch.FieldError(name, problem)
    new = object.__new__(cls)
    state = new.__dict__
    state.update(obj.__dict__)
    for key in _CACHED:
        state.pop(key, None)
    state.update(changes)
    post = getattr(cls, "__post_init__", None)
    if post is not None:
        post(new)
    return new


def cached_run_id(scenario: Scenario) -> str | None:
    """The run id :class:`SampleTemplate` computed for ``scenario``, if it made it."""
    return getattr(scenario, "__dict__", {}).get(_RUN_ID)
