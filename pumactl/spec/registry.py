"""Plugins: what packages outside the core add to it, found through entry points.

The core never imports a plugin. A plugin (the FPGA side, :mod:`hdl_gen`, is one)
declares an entry point in the group ``pumactl.plugins`` that names a
:class:`Plugin`; the core asks this registry, at the moment it needs them, for

- the controller types (:class:`ControllerType`): a spec class (its YAML ``type``), a
  factory, and the law's compiled-kernel and hardware forms when it has them. The core's
  own laws are a plugin too (``pumactl.control.builtin``), loaded first;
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

import contextlib
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

GROUP = "pumactl.plugins"
CORE = "pumactl"  # the entry point of the core's own controller types: loaded first


class PluginWarning(UserWarning):
    """An installed plugin did not load (the core goes on without it)."""


@dataclass(frozen=True)
class ControllerType:
    """One controller type, as a plugin contributes it.

    Attributes
    ----------
    spec : type
        Its spec: a :class:`pumactl.spec.schema.Schema` subclass of
        ``pumactl.spec.scenario.ControllerBase`` with a ``type: Literal["name"]`` field
        (the YAML ``controller.type``), decorated with
        :func:`~pumactl.spec.schema.schema`.
    build : callable
        ``build(specs, gains, base)`` -> the controller of a batch of specs:
        ``gains(*names)`` stacks each named spec field to (N, n_joints), and ``base``
        holds the controller's ``model``, ``rate`` and ``velocity`` (and ``tuner`` for a
        ``tuned`` type), the keywords of :class:`pumactl.control.base.SampledController`.
    tuned : bool
        The law has the online lambda tuning (its spec a ``tuning`` section): ``base``
        then carries the batch's :class:`~pumactl.control.tuning.LambdaTuner` (or None).
    kernel : object or None
        The law's compiled form (a :class:`pumactl.control.lane_law.LaneLaw`), when the
        compiled kernel can run it; the controller's ``kernel_law()`` gives it with its
        gains.
    hardware : callable or None
        A loader of the law's fixed-point datapath (called when it is needed, so that
        loading the plugin stays cheap; it returns a hardware law, the FPGA plugin's
        ``hdl_gen.design.law.DatapathLaw``), or None.
    """

    spec: type
    build: Callable[..., Any]
    tuned: bool = False
    kernel: Any = None
    hardware: Any = None

    @property
    def name(self) -> str:
        """The YAML ``controller.type`` of this type."""
        from pumactl.spec.schema import tag_of

        return tag_of(self.spec)


@dataclass(frozen=True)
class Plugin:
    """What one plugin adds.

    Attributes
    ----------
    name : str
        Shown in messages, e.g. ``"hdl_gen"``.
    controllers : sequence of ControllerType
        The controller types it adds (a ``type`` already taken is refused, with a
        warning, and the first one kept).
    hardware : mapping of str to callable
        Hardware laws for controller types another plugin owns: ``type`` -> a loader
        that returns the law (called when it is needed, so that loading the plugin stays
        cheap). The FPGA plugin gives the core's ``fuzzy_smc`` its datapath this way; a
        type's own ``ControllerType.hardware`` comes first.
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
    controllers: tuple[ControllerType, ...] = ()
    hardware: Mapping[str, Callable[[], Any]] = field(default_factory=dict)
    sections: Mapping[str, type] = field(default_factory=dict)
    arithmetics: Mapping[str, Callable[..., Any]] = field(default_factory=dict)
    checks: tuple[Callable[[Any], None], ...] = ()
    describe: Callable[[Any, Any, set], list[str]] | None = None
    commands: Callable[[Any], None] | None = None


_registered: list[Plugin] = []
_loaded: list[Plugin] | None = None
_failed: list[str] = []
_shipped_only = False
DISTRIBUTION = "pumactl"  # the distribution whose plugins ship with pumactl (hdl_gen's too)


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
        # the core's own controller types first: the first is the default variant
        for ep in sorted(entry_points(group=GROUP), key=lambda e: (e.name != CORE, e.name)):
            if _shipped_only and (ep.dist is None or ep.dist.name != DISTRIBUTION):
                continue
            try:
                plugin = ep.load()
            except Exception as err:  # noqa: BLE001 - a broken plugin must not break the core
                why = f"plugin {ep.name!r} ({ep.value}) did not load: {type(err).__name__}: {err}"
                _failed.append(why)
                warnings.warn(f"pumactl {why}; it is ignored", PluginWarning, stacklevel=2)
                continue
            found.append(plugin() if callable(plugin) and not isinstance(plugin, Plugin)
                         else plugin)
        _loaded = found + ([] if _shipped_only else _registered)
    return _loaded


@contextlib.contextmanager
def shipped_only() -> Iterator[None]:
    """Within it, only the plugins pumactl itself ships (its own distribution's entry
    points: its laws and the FPGA side): what the generated reference pages describe,
    since every install has those and no other."""
    global _loaded, _shipped_only
    saved = _loaded, _shipped_only, list(_failed)
    _loaded, _shipped_only = None, True
    try:
        yield
    finally:
        _loaded, _shipped_only = saved[:2]
        _failed[:] = saved[2]


def failures() -> list[str]:
    """Why each installed plugin that did not load failed, one line each."""
    plugins()
    return list(_failed)


def controller_types() -> dict[str, ControllerType]:
    """Every controller type, by its YAML ``type``, the core's first (the default).

    Raises
    ------
    RuntimeError
        When no plugin gives one: pumactl itself is not installed (its entry points are
        its own controller types).
    """
    global _types
    if _types is None or _types[0] is not plugins():
        out: dict[str, ControllerType] = {}
        for p in plugins():
            for kind in p.controllers:
                if kind.name in out:
                    why = (f"plugin {p.name!r}: controller type {kind.name!r} is already "
                           "registered; the first is kept")
                    if why not in _failed:
                        _failed.append(why)
                        warnings.warn(f"pumactl {why}", PluginWarning, stacklevel=2)
                    continue
                out[kind.name] = kind
        if not out:
            raise RuntimeError("no controller type is registered: pumactl's entry points "
                               "are missing (install it: pip install -e . or pip install .)")
        _types = (plugins(), out)
    return _types[1]


def controller_specs() -> tuple[type, ...]:
    """The spec classes of every controller type, the default first."""
    return tuple(kind.spec for kind in controller_types().values())


def controller_type(spec: Any) -> ControllerType:
    """The controller type of a controller spec (an instance of a registered spec class).

    Raises
    ------
    TypeError
        A spec of no registered type.
    """
    for kind in controller_types().values():
        if type(spec) is kind.spec:
            return kind
    raise TypeError(f"no controller type is registered for {type(spec).__name__}")


_types: tuple[list, dict[str, ControllerType]] | None = None


def hardware_law(name: str) -> Any:
    """The hardware law of controller type ``name`` (its own ``ControllerType.hardware``,
    else the first plugin's that gives one), or None: no hardware implements it."""
    kind = controller_types().get(name)
    if kind is not None and kind.hardware is not None:
        return kind.hardware()
    for p in plugins():
        if name in p.hardware:
            return p.hardware[name]()
    return None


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
