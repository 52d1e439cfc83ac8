"""The scenario schema: defaults, validation errors, overrides."""

from __future__ import annotations

import math
import re

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from pumactl import spec
from pumactl.batch import limits
from pumactl.spec import BoundaryLayerSpec, Scenario, StepSpec
from pumactl.spec.errors import ConfigError
from pumactl.spec.schema import describe_schema

from .conftest import CONFIGS


def load_text(tmp_path, text: str, overrides=()) -> Scenario:
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return spec.load(path, overrides)


def error_of(tmp_path, text: str, overrides=()) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_text(tmp_path, text, overrides)
    return info.value


def test_empty_file_gives_the_documented_defaults(tmp_path):
    s = load_text(tmp_path, "")
    assert isinstance(s.controller, BoundaryLayerSpec)
    assert s.controller.lambda_ == (3.0, 6.0, 6.0)  # Table 3, data1
    assert s.controller.K == (30.0,) * 3 and s.controller.phi == (0.1,) * 3
    assert s.controller.rate == 1000.0
    assert isinstance(s.trajectory, StepSpec) and s.trajectory.final == (1.0, 1.0, 1.0)
    assert s.disturbance.type == "none"
    assert s.plant.uncertainty.mode == "nominal" and s.plant.torque_limit is None


def test_scalar_gain_broadcasts_and_list_is_per_joint(tmp_path):
    s = load_text(tmp_path, "controller: {K: 300, lambda: [30, 60, 60]}")
    assert s.controller.K == (300.0, 300.0, 300.0)
    assert s.controller.lambda_ == (30.0, 60.0, 60.0)


@pytest.mark.parametrize(("text", "key", "fragment"), [
    ("controller: {K: -3}", "controller.K", "must be positive, got [-3.0, -3.0, -3.0]"),
    ("controller: {phi: 0}", "controller.phi", "must be positive"),
    ("controller: {lambda: [1, 2]}", "controller.lambda", "got 2 values"),
    ("controller: {K: .nan}", "controller.K", "finite"),
    ("controller: {K: .inf}", "controller.K", "finite"),
    ("controller: {K: fast}", "controller.K", "expected a number"),
    ("controller: {Kgain: 3}", "controller.Kgain", "unknown key"),
    ("controller: {type: pid}", "controller.type", "must be one of"),
    ("controller: {type: []}", "controller.type", "must be one of"),  # found by the fuzz test
    ("controller: {type: smc, phi: 0.1}", "controller.phi",
     "not a key of type 'smc' (it belongs to boundary_layer"),
    ("bogus: 1", "bogus", "unknown key"),
    ("sim: {duration: 0}", "sim.duration", "must be positive"),
    ("sim: {substeps: 0}", "sim.substeps", "must be from 1 to 10000"),
    ("sim: {substeps: 1.5}", "sim.substeps", "expected an integer"),
    ("controller: {rate: -1000}", "controller.rate", "must be positive"),
    ("controller: {rate: 1}\nsim: {duration: 0.5}", "controller.rate", "longer than"),
    ("disturbance: {type: band_limited_noise, sample_time: 0.00015}",
     "disturbance.sample_time", "whole multiple"),
    ("disturbance: {type: band_limited_noise, joints: [true, 1, false]}",
     "disturbance.joints", "true/false"),
    ("plant: {uncertainty: {mode: plant}}", "plant.uncertainty.mode", "controller.model"),
    ("plant: {uncertainty: {overrides: {I99: 1}}}", "plant.uncertainty.overrides", "I99"),
    ("plant: {uncertainty: {mode: corner, corner: {I1: 2}}}", "plant.uncertainty.corner",
     "-1, 0 or +1"),
    ("output: {plots: yes please}", "output.plots", "true or false"),
    ("controller: {type: fuzzy_smc, sigma: 100, Gamma: 50}", "controller.sigma", "below 1"),
    ("controller: {type: fuzzy_smc, estimators: [F1, F4]}", "controller.estimators", "F1, F2"),
    ("controller: {type: fuzzy_smc, fuzzy: {q_range: [1, -1]}}", "controller.fuzzy.q_range",
     "low < high"),
    ("controller: {tuning: {alpha_min: 1.1}}", "controller.tuning.alpha_min", "contain 1"),
    ("seed: true", "seed", "expected an integer"),
    ("controller: 5", "controller", "expected a mapping"),
])
def test_bad_values_name_the_file_key_and_problem(tmp_path, text, key, fragment):
    err = error_of(tmp_path, text)
    assert err.key == key
    assert fragment in err.problem
    message = str(err)
    assert message.startswith(str(tmp_path / "s.yaml"))
    assert "\n" not in message


def test_memory_budget_is_checked_before_a_run(tmp_path):
    # Not a schema rule (it needs duration x rate): pumactl.batch.limits, which validate,
    # run and sweep call before anything runs.
    s = load_text(tmp_path, "sim: {duration: 1.0e9}")
    with pytest.raises(ConfigError) as info:
        limits.check(s, str(tmp_path / "s.yaml"))
    assert info.value.key == "sim.duration" and "MiB of time series" in info.value.problem
    assert str(info.value).startswith(str(tmp_path / "s.yaml")) and "\n" not in str(info.value)


def test_malformed_yaml_and_missing_file(tmp_path):
    err = error_of(tmp_path, "controller: {K: [1, 2")
    assert "malformed YAML" in err.problem and "line" in err.problem
    err = error_of(tmp_path, "- 1\n- 2\n")
    assert "expected a mapping of keys at the top" in err.problem
    with pytest.raises(ConfigError, match="no such file"):
        spec.load(tmp_path / "missing.yaml")


def test_overrides_are_parsed_as_yaml(tmp_path):
    s = load_text(tmp_path, "", ["controller.K=300", "controller.lambda=[3,6,6]",
                                 "disturbance.type=band_limited_noise", "sim.duration=2"])
    assert s.controller.K == (300.0,) * 3
    assert s.controller.lambda_ == (3.0, 6.0, 6.0)
    assert s.disturbance.type == "band_limited_noise"
    assert s.sim.duration == 2.0


def test_bad_overrides(tmp_path):
    err = error_of(tmp_path, "", ["controller.K"])
    assert "KEY=VALUE" in err.problem
    err = error_of(tmp_path, "", ["sim.duration=2", "controller.K=-1"])
    assert err.key == "controller.K" and err.source.endswith("(--set controller.K=-1)")
    err = error_of(tmp_path, "sim: {duration: 2}", ["sim.duration.x=1"])
    assert err.key == "sim.duration" and "not a mapping" in err.problem
    err = error_of(tmp_path, "", ["controller.K=[1, 2"])
    assert "not valid YAML" in err.problem


def test_resolved_config_round_trips(tmp_path):
    s = load_text(tmp_path, (CONFIGS / "step_noise.yaml").read_text())
    text = yaml.safe_dump(spec.resolved_dict(s), sort_keys=False)
    assert spec.from_dict(yaml.safe_load(text)) == s
    assert "\n  lambda:" in text and "lambda_:" not in text


def test_every_key_is_documented():
    rows = describe_schema(Scenario)
    assert {"controller.lambda", "controller.K", "controller.phi", "controller.A",
            "trajectory.final", "disturbance.relative_amplitude"} <= {r[0] for r in rows}
    for key, _type, _default, doc in rows:
        text = re.sub(r"^\[[\w, ]+\]", "", doc).strip()  # drop the "[variant]" prefix
        assert text, f"{key} has no doc"


def test_exponent_floats_are_numbers(tmp_path):
    # PyYAML alone would read 1e-10 as the string "1e-10"
    s = load_text(tmp_path, "sim: {rtol: 1e-10, atol: 1E-12, duration: 2e0}")
    assert s.sim.rtol == 1e-10 and s.sim.atol == 1e-12 and s.sim.duration == 2.0


@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0,
                          max_size=4)))
def test_gain_validation_property(value):
    """A gain is accepted exactly when it is 1 or 3 finite positive numbers."""
    values = value if isinstance(value, list) else [value]
    valid = (not isinstance(value, list) or len(value) == 3) and all(
        math.isfinite(v) and v > 0 for v in values)
    try:
        s = spec.from_dict({"controller": {"K": value}}, "prop.yaml")
    except ConfigError as err:
        assert not valid
        assert err.key.startswith("controller.K")
    else:
        assert valid
        assert len(s.controller.K) == 3 and all(k > 0 for k in s.controller.K)


@given(st.dictionaries(st.text(min_size=1, max_size=8), st.integers(), max_size=3))
def test_unknown_top_level_keys_are_rejected(extra):
    known = {"name", "seed", "plant", "trajectory", "disturbance", "controller", "sim",
             "metrics", "output", *spec.registry.sections()}  # + the plugin sections
    unknown = set(extra) - known
    if not unknown:
        return
    with pytest.raises(ConfigError, match="unknown key"):
        spec.from_dict({k: v for k, v in extra.items() if k in unknown}, "prop.yaml")
