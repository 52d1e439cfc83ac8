"""Plugins: what packages outside the core add to it, found through entry points.

The core never imports a plugin. A plugin (the FPGA side, :mod:`hdl_gen`, is one)
declares an entry point in the group ``pumactl.plugins`` that names a
:class:`Plugin`; the core asks this registry, at the moment it needs them, for

- the extra scenario sections (``hdl``), each a schema dataclass with defaults;
- the controllers of a non-float ``controller.arithmetic`` (``fixed``);
- cross-section checks that run after a scenario is built;
- the lines ``pumactl validate`` prints for the plugin's sections;
- its command-line commands (``export-vhdl``, ...), which the CLI adds to its own.

A plugin that fails to load is left out and remembered (:func:`failures`), so the
core's own commands keep working and the CLI can say why the plugin's are missing.

This is how pytest and amaranth load their plugins. Tests and scripts can also
:func:`register` a plugin object in-process.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

GROUP = "pumactl.plugins"


class PluginWarning(UserWarning):
    """An installed plugin did not load (the core goes on without it)."""


@dataclass(frozen=True)
class Plugin:
    """What one plugin adds.

    Attributes
    ----------
    name : str
        Shown in messages, e.g. ``"hdl_gen"``.
    sections : mapping of str to type
        Top-level scenario keys and the schema class of each: a subclass of
        :class:`pumactl.spec.schema.Schema` decorated with
        :func:`~pumactl.spec.schema.schema`, every field with a default (an absent
        section is its defaults).
    arithmetics : mapping of str to callable
        ``controller.arithmetic`` value -> factory. A factory is called as
        ``factory(specs, *, model, tuner, sections)`` with the controller specs
        of one batch, the controllers' model, the lambda tuner (or None) and the
        batch's plugin sections, and returns a controller.
    checks : sequence of callable
        ``check(scenario)``, run after a scenario is built; raises
        :class:`~pumactl.spec.errors.FieldError` naming the key.
    describe : callable or None
        ``describe(scenario, path, keys)`` -> the lines ``pumactl validate`` prints for
        a scenario file whose top-level keys are ``keys`` (empty when none of the
        plugin's sections is there).
    commands : callable or None
        ``commands(app)`` adds the plugin's commands to the CLI's Typer ``app``. A
        command reports bad input by raising :class:`~pumactl.spec.errors.PumactlError`
        (or an ``OSError``); the CLI prints it as its one line with exit 2.
    """

    name: str
    sections: Mapping[str, type] = field(default_factory=dict)
    arithmetics: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    checks: tuple[Callable[[Any], None], ...] = ()
    describe: Callable[[Any, Any, set], list[str]] | None = None
    commands: Callable[[Any], None] | None = None


_registered: list[Plugin] = []
_loaded: list[Plugin] | None = None
_failed: list[str] = []


def register(plugin: Plugin) -> None:
    """Add a plugin in-process (in addition to the installed entry points)."""
    global _loaded
    _registered.append(plugin)
    _loaded = None


def plugins() -> list[Plugin]:
    """The installed plugins (entry points, loaded once) and the registered ones."""
    global _loaded
    if _loaded is None:
        found = []
        _failed.clear()
        for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
            try:
                plugin = ep.load()
            except Exception as err:  # noqa: BLE001 - a broken plugin must not break the core
                why = f"plugin {ep.name!r} ({ep.value}) did not load: {type(err).__name__}: {err}"
                _failed.append(why)
                warnings.warn(f"pumactl {why}; it is ignored", PluginWarning, stacklevel=2)
                continue
            found.append(plugin() if callable(plugin) and not isinstance(plugin, Plugin)
                         else plugin)
        _loaded = found + _registered
    return _loaded


def failures() -> list[str]:
    """Why each installed plugin that did not load failed, one line each."""
    plugins()
    return list(_failed)


def sections() -> dict[str, type]:
    """Every plugin section: top-level key -> schema dataclass."""
    out: dict[str, type] = {}
    for p in plugins():
        out.update(p.sections)
    return out


def arithmetics() -> dict[str, Callable[..., Any]]:
    """Every non-float arithmetic: name -> controller factory."""
    out: dict[str, Callable[..., Any]] = {}
    for p in plugins():
        out.update(p.arithmetics)
    return out


def checks() -> list[Callable[[Any], None]]:
    return [c for p in plugins() for c in p.checks]
