"""A law the FPGA datapath implements, as a value.

The datapath is written once against :class:`hdl_gen.design.datapath.Ops` and becomes
the integer model, the MyHDL RTL and the serial schedule. What a law brings to that
seam is a :class:`DatapathLaw`: its inputs and their formats, its data signals and the
range key that bounds each, its gain registers, the :class:`Ops` families it uses
beyond the core operations, how a controller spec becomes its formats (a
:class:`~hdl_gen.design.fixed.FixedSpec`), why a spec is not the law, and the sample
itself as a function of an ``Ops`` backend.

A law is chosen by controller type through the registry
(:func:`pumactl.spec.registry.hardware_law`): a type's own ``hardware``, or a plugin's
``hardware`` mapping (this package gives the core's ``fuzzy_smc`` its datapath so,
:data:`hdl_gen.plugin.PLUGIN`). The FixedSpec carries it, so every backend runs the
law the design was made for.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class DatapathLaw:
    """One law of the FPGA datapath.

    Attributes
    ----------
    name : str
        Its controller type.
    inputs : tuple of str
        The per-joint inputs, in port order (the RTL's ports, the register map, the
        vectors and the host read this table).
    input_formats : mapping of str to str
        Each input's data signal (a key of ``signals``).
    signals : mapping of str to (str, str)
        Every data signal: (the range key that bounds it, what it is).
    gains : mapping of str to str
        Every gain register and what it is.
    families : tuple of str
        The :class:`~hdl_gen.design.datapath.Ops` families it uses beyond the core
        operations (``"fuzzy_rules"``); a backend without one is refused.
    problem : callable
        ``problem(spec)`` -> (key, why) when a controller spec is not this law as the
        hardware implements it, else None.
    design : callable
        ``design(spec, hdl, source)`` -> the :class:`~hdl_gen.design.fixed.FixedSpec`.
    sample : callable
        ``sample(ops)``: one joint's sample on an ``Ops`` backend.
    clamps : tuple of str
        Labels whose clamp is the law's own function, not a saturation (a sign computed
        by saturating a product): not counted in ``fixed_point_saturations``.
    floors : callable
        ``floors(spec)`` -> range key -> a bound ``hdl-ranges`` may not propose below
        (the fuzzy SMC's universes); none by default.
    """

    name: str
    inputs: tuple[str, ...]
    input_formats: Mapping[str, str]
    signals: Mapping[str, tuple[str, str]]
    gains: Mapping[str, str]
    families: tuple[str, ...]
    problem: Callable[[Any], tuple[str, str] | None]
    design: Callable[..., Any]
    sample: Callable[[Any], None]
    clamps: tuple[str, ...] = ()
    floors: Callable[[Any], dict[str, float]] = lambda spec: {}

    def run(self, ops) -> None:
        """The law's sample on ``ops``, once the backend is known to have its families."""
        missing = [f for f in self.families if f not in ops.families()]
        if missing:
            raise TypeError(f"{type(ops).__name__} lacks the Ops families {missing} that "
                            f"the {self.name} datapath uses")
        self.sample(ops)


@functools.cache
def fuzzy_smc() -> DatapathLaw:
    """The model-free fuzzy SMC's datapath (:mod:`hdl_gen.design.datapath`): the loader
    the plugin registers for the core's ``fuzzy_smc`` type (its modules import numpy,
    so the law is built when first needed, not when the plugin loads)."""
    from hdl_gen.design import datapath, fixed

    return DatapathLaw("fuzzy_smc", datapath.INPUTS, datapath.INPUT_FORMATS,
                       fixed.DATA_SIGNALS, fixed.GAINS, ("fuzzy_rules",),
                       fixed.fuzzy_smc_problem, fixed.fuzzy_smc_design,
                       datapath.joint_datapath, floors=fixed.universe_floors)
