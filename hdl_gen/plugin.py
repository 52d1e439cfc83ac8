"""The FPGA side as a pumactl plugin: the ``hdl`` section and ``arithmetic: fixed``.

``pyproject.toml`` names :data:`PLUGIN` under the entry-point group
``pumactl.plugins``; the core finds it through :mod:`pumactl.spec.registry` and
never imports this package.
"""

from __future__ import annotations

import numpy as np

from hdl_gen.design.law import fuzzy_smc as fuzzy_smc_law
from hdl_gen.design.spec import HdlSpec
from pumactl.spec import ConfigError, FieldError, Scenario
from pumactl.spec.registry import Plugin


def check_fixed(scenario: Scenario) -> None:
    """An ``arithmetic: fixed`` scenario must describe a datapath whose formats exist:
    checked when the scenario is built, so that ``validate`` reports it as one line."""
    c = scenario.controller
    if c.arithmetic != "fixed":
        return
    from hdl_gen.design.fixed import from_controller, law_problem

    problem = law_problem(c)
    if problem is not None:
        raise FieldError("controller.arithmetic", f"fixed is the FPGA datapath: {problem[0]}: "
                         f"{problem[1]}")
    try:  # the formats must exist before a run
        from_controller(c, scenario.hdl)
    except ConfigError as err:
        raise FieldError(err.key, err.problem) from None


def make_fixed(specs, *, model, tuner, sections):
    """The bit-true integer datapath as the controller of a batch of specs."""
    from hdl_gen.bittrue.model import FixedPointController
    from hdl_gen.design.fixed import from_controller

    hdl = sections.get("hdl") or HdlSpec()
    fixed = [from_controller(s, hdl) for s in specs]
    codes = {k: np.array([f.gains[k] for f in fixed]) for k in fixed[0].gains}
    return FixedPointController(fixed[0], codes, tuner=tuner)


def describe(scenario: Scenario, path, keys: set) -> list[str]:
    """``pumactl validate``'s line for an FPGA config: its datapath's formats must exist,
    as ``export-vhdl`` needs them."""
    if "hdl" not in keys:
        return []
    from hdl_gen.design.fixed import from_scenario, law_problem

    problem = law_problem(scenario.controller)
    if problem is not None:
        return [f"hdl: present, but {problem[0]}: {problem[1]}"]

    fixed = from_scenario(scenario, str(path))
    h = scenario.hdl
    return [f"FPGA datapath: ok ({len(fixed.formats)} signal formats, {h.word_length}-bit "
            f"words, {h.architecture}, pipeline {h.pipeline}, {h.gains} gains, estimators "
            f"{', '.join(fixed.estimators) or 'none'})"]


def commands(app) -> None:
    """The FPGA commands, added to the ``pumactl`` CLI (:mod:`hdl_gen.app.cli`)."""
    from hdl_gen.app.cli import register

    register(app)


# the core's fuzzy_smc gets its datapath here (hdl_gen.design.law), built when first needed
PLUGIN = Plugin(name="hdl_gen", hardware={"fuzzy_smc": fuzzy_smc_law},
                sections={"hdl": HdlSpec}, arithmetics={"fixed": make_fixed},
                checks=(check_fixed,), describe=describe, commands=commands)
