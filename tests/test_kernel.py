"""The compiled kernel and the numpy loop are the same simulation (to 1e-12 rad)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pumactl import spec as config
from pumactl.batch import limits, runner
from pumactl.plant import compiled as plant_compiled
from pumactl.sim import kernel
from pumactl.sim.loop import simulate
from pumactl.spec.errors import ConfigError, PumactlError

from .test_batch import variants

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba is not installed")


def both_engines(scenarios):
    setup = runner.build_batch(scenarios)
    results = {}
    for engine in ("numpy", "numba"):
        settings = replace(setup.settings, engine=engine)
        results[engine] = simulate(setup.plant, setup.controller, setup.reference,
                                   setup.disturbance, settings, setup.q0, setup.qd0,
                                   setup.torque_limit)
    return results["numpy"], results["numba"]


def assert_same(a, b, atol=1e-12):
    for name in ("q", "qd", "tau", "s", "disturbance"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        np.testing.assert_allclose(x, y, rtol=0, atol=atol * max(1.0, np.nanmax(np.abs(x))),
                                   equal_nan=True, err_msg=name)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.diverged_joint, b.diverged_joint)
    np.testing.assert_array_equal(a.valid, b.valid)


def test_batch_of_varied_scenarios():
    a, b = both_engines(variants(1.0))
    assert_same(a, b)


@pytest.mark.parametrize("controller", [
    {"type": "smc"},
    {"type": "boundary_layer", "velocity": "difference"},
    {"type": "pd_gravity", "Kp": 50, "Kd": 20},
    {"type": "computed_torque"},
])
def test_every_law_with_options(controller):
    data = {"controller": controller, "sim": {"duration": 1.0, "substeps": 2},
            "plant": {"viscous": 1.0, "coulomb": 0.5, "torque_limit": [80, 150, 40],
                      "uncertainty": {"mode": "corner"}},
            "trajectory": {"type": "quintic", "duration": 0.8}}
    a, b = both_engines([config.from_dict(data)])
    assert_same(a, b)


def test_position_noise_and_divergence():
    quiet = config.from_dict({"sim": {"duration": 1.0},
                              "disturbance": {"type": "band_limited_noise", "inject": "position",
                                              "relative_amplitude": 0.01}})
    wild = config.from_dict({"sim": {"duration": 1.0},
                             "disturbance": {"type": "band_limited_noise", "inject": "position",
                                             "relative_amplitude": 0.01},
                             "controller": {"K": 1.0e7}})
    a, b = both_engines([quiet, wild])
    assert list(b.status) == ["ok", "diverged"]
    assert_same(a, b)


def test_unsupported_laws_fall_back_and_numba_is_refused_for_them():
    s = config.from_dict({"sim": {"duration": 0.1, "integrator": "solve_ivp"}})
    assert runner.run_scenario(s).result.status[0] == "ok"  # auto: numpy
    for bad in ({"sim": {"engine": "numba", "integrator": "solve_ivp"}},
                {"sim": {"engine": "numba"}, "controller": {"type": "fuzzy_smc"}},
                {"sim": {"engine": "numba"}, "controller": {"tuning": {"enabled": True}}}):
        scenario = config.from_dict(bad)  # valid data; the engine is checked before a run
        with pytest.raises(ConfigError, match="sim.engine: numba was asked for, but"):
            limits.check(scenario, "<test>")
        with pytest.raises(PumactlError, match="sim.engine: numba was asked for"):
            runner.run_scenario(scenario)


def test_without_numba_auto_uses_the_numpy_loop(monkeypatch):
    s = config.from_dict({"sim": {"duration": 0.2}})
    with_kernel = runner.run_scenario(s)
    monkeypatch.setattr(plant_compiled, "numba", None)  # what engine.select asks
    assert not kernel.available()
    without = runner.run_scenario(s)
    np.testing.assert_allclose(without.result.q, with_kernel.result.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("controller", [
    {"type": "fuzzy_smc", "model_free": True},
    {"type": "boundary_layer", "tuning": {"enabled": True}},
])
def test_python_loop_with_the_compiled_plant_step(controller):
    """Laws without a kernel run in the Python loop; its RK4 plant step is compiled
    (engine auto) or numpy (engine numpy): the same simulation."""
    data = {"controller": controller, "sim": {"duration": 1.0, "substeps": 2},
            "plant": {"viscous": 0.5, "uncertainty": {"mode": "corner"}},
            "disturbance": {"type": "band_limited_noise"}}
    auto = runner.run_scenario(config.from_dict(data)).result
    data["sim"]["engine"] = "numpy"
    pure = runner.run_scenario(config.from_dict(data)).result
    assert_same(auto, pure)
    for name, values in pure.extras.items():
        np.testing.assert_allclose(auto.extras[name], values, rtol=0, atol=1e-9, err_msg=name)
