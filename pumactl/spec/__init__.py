"""The spec layer: typed configuration, its loading and its errors; imports nothing above.

Public API (what the other layers and plugins use)::

    load(path, overrides)      a scenario file with --set overrides -> Scenario
    from_dict(data, source)    plain data -> Scenario
    resolved_dict(scenario)    Scenario -> plain data, every default filled in
    config_hash(obj)           the hash of a resolved config (run ids, export ids)
    Scenario and its sections  (pumactl.spec.scenario)
    SweepSpec                  the sweep spec schema (pumactl.spec.sweep)
    TuneSpec                   the tune spec schema (pumactl.spec.tune)
    ConfigError, FieldError, PumactlError
    registry                   plugins: extra sections and arithmetics
    schema.option, section, positive, nonnegative, at_least
                               what a plugin declares its section with (hdl_gen/spec.py)
"""

from pumactl.spec import registry
from pumactl.spec.errors import ConfigError, FieldError, PumactlError
from pumactl.spec.hashing import config_hash
from pumactl.spec.loading import from_dict, load, resolved_dict
from pumactl.spec.scenario import (
    BandLimitedNoiseSpec,
    BoundaryLayerSpec,
    ComputedTorqueSpec,
    ControllerBase,
    ControllerSpec,
    DisturbanceSpec,
    FuzzySetsSpec,
    FuzzySmcSpec,
    MetricsSpec,
    NoDisturbance,
    OutputSpec,
    PdGravitySpec,
    PlantSpec,
    QuinticSpec,
    Scenario,
    SimSpec,
    SineSpec,
    SmcSpec,
    SmoothStepSpec,
    StepSpec,
    SurfaceBase,
    TrajectorySpec,
    TuningSpec,
    Uncertainty,
)
from pumactl.spec.sweep import MonteCarloSpec, SweepSpec
from pumactl.spec.tune import TuneSpec
from pumactl.spec.yamlio import apply_override, lookup, parse_override, read_yaml, yaml_load

SCHEMAS = {"scenario": (Scenario, "pumactl scenario"),
           "sweep": (SweepSpec, "pumactl sweep spec"),
           "tune": (TuneSpec, "pumactl tune spec")}


def json_schema(kind: str = "scenario") -> dict:
    """The JSON Schema of ``kind`` (``"scenario"``, ``"sweep"`` or ``"tune"``), plugin
    sections included.

    Raises
    ------
    PumactlError
        For another ``kind``.
    """
    from pumactl.spec.schema import json_schema as build_schema

    if kind not in SCHEMAS:
        raise PumactlError(f"schema: must be one of {', '.join(SCHEMAS)}, got {kind!r}")
    cls, title = SCHEMAS[kind]
    return build_schema(cls, title)

__all__ = [
    "BandLimitedNoiseSpec", "BoundaryLayerSpec", "ComputedTorqueSpec", "ConfigError",
    "ControllerBase", "ControllerSpec", "DisturbanceSpec", "FieldError", "FuzzySetsSpec",
    "FuzzySmcSpec",
    "MetricsSpec", "MonteCarloSpec", "NoDisturbance", "OutputSpec", "PdGravitySpec",
    "PlantSpec", "PumactlError", "QuinticSpec", "Scenario", "SimSpec", "SineSpec", "SmcSpec",
    "SmoothStepSpec", "StepSpec", "SurfaceBase", "SweepSpec", "TrajectorySpec", "TuneSpec",
    "TuningSpec",
    "Uncertainty",
    "apply_override", "config_hash", "from_dict", "json_schema", "load", "lookup",
    "parse_override",
    "read_yaml", "registry", "resolved_dict", "yaml_load",
]
