"""The compiled kernel and the numpy loop are the same simulation (to 1e-12 rad)."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import spec
from pumactl.batch import limits, runner
from pumactl.plant import compiled as plant_compiled
from pumactl.sim import kernel
from pumactl.spec.errors import ConfigError, PumactlError
from pumactl.testing import assert_same, both_engines

from .test_batch import variants

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba is not installed")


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
    a, b = both_engines([spec.from_dict(data)])
    assert_same(a, b)


def test_position_noise_and_divergence():
    quiet = spec.from_dict({"sim": {"duration": 1.0},
                              "disturbance": {"type": "band_limited_noise", "inject": "position",
                                              "relative_amplitude": 0.01}})
    wild = spec.from_dict({"sim": {"duration": 1.0},
                             "disturbance": {"type": "band_limited_noise", "inject": "position",
                                             "relative_amplitude": 0.01},
                             "controller": {"K": 1.0e7}})
    a, b = both_engines([quiet, wild])
    assert list(b.status) == ["ok", "diverged"]
    assert_same(a, b)


def test_unsupported_laws_fall_back_and_numba_is_refused_for_them():
    s = spec.from_dict({"sim": {"duration": 0.1, "integrator": "solve_ivp"}})
    assert runner.run_scenario(s).result.status[0] == "ok"  # auto: numpy
    for bad in ({"sim": {"engine": "numba", "integrator": "solve_ivp"}},
                {"sim": {"engine": "numba"},
                 "controller": {"type": "fuzzy_smc", "fuzzy": {"membership": "gaussian"}}}):
        scenario = spec.from_dict(bad)  # valid data; the engine is checked before a run
        with pytest.raises(ConfigError, match="sim.engine: numba was asked for, but"):
            limits.check(scenario, "<test>")
        with pytest.raises(PumactlError, match="sim.engine: numba was asked for"):
            runner.run_scenario(scenario)


def test_without_numba_auto_uses_the_numpy_loop(monkeypatch):
    s = spec.from_dict({"sim": {"duration": 0.2}})
    with_kernel = runner.run_scenario(s)
    monkeypatch.setattr(plant_compiled, "numba", None)  # what engine.select asks
    assert not kernel.available()
    without = runner.run_scenario(s)
    np.testing.assert_allclose(without.result.q, with_kernel.result.q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("controller", [
    {"type": "fuzzy_smc", "model_free": True, "fuzzy": {"membership": "gaussian"}},
    {"type": "fuzzy_smc", "fuzzy": {"membership": "gaussian"}, "tuning": {"enabled": True}},
])
def test_python_loop_with_the_compiled_plant_step(controller):
    """Laws without a kernel run in the Python loop; its RK4 plant step is compiled
    (engine auto) or numpy (engine numpy): the same simulation."""
    data = {"controller": controller, "sim": {"duration": 1.0, "substeps": 2},
            "plant": {"viscous": 0.5, "uncertainty": {"mode": "corner"}},
            "disturbance": {"type": "band_limited_noise"}}
    auto = runner.run_scenario(spec.from_dict(data)).result
    data["sim"]["engine"] = "numpy"
    pure = runner.run_scenario(spec.from_dict(data)).result
    assert_same(auto, pure)
    for name, values in pure.extras.items():
        np.testing.assert_allclose(auto.extras[name], values, rtol=0, atol=1e-9, err_msg=name)


FUZZY_VARIANTS = [
    {},
    {"model_free": True, "sigma": 0.05, "velocity": "difference"},
    {"estimators": ["F1", "F3"], "fuzzy": {"q_sets": 3, "x_sets": 6}, "Gamma": [20, 50, 80]},
    {"theta_max": 2.0, "Gamma": 5000},          # the projection box is reached
    {"adapt": False},
    {"estimators": []},                          # the SMC-only law: F = 0
    {"tuning": {"enabled": True, "rate": 100}},
    {"model_free": True, "tuning": {"enabled": True, "rate": 50, "lambda_min": [1, 2, 2],
                                    "lambda_max": [9, 9, 9]}},
]


def fuzzy_scenario(change, duration=1.5, **extra):
    controller = {"type": "fuzzy_smc", "lambda": [3, 6, 6], "KD": 30, "W": 30, "phi": 0.1,
                  "Gamma": 50, "theta_max": 200, **change}
    return spec.from_dict({"controller": controller, "sim": {"duration": duration},
                             "plant": {"uncertainty": {"mode": "corner"}, "viscous": 0.5},
                             "disturbance": {"type": "band_limited_noise"}, **extra})


def assert_same_extras(a, b, atol=1e-12):
    assert list(a.extras) == list(b.extras)
    for name, x in a.extras.items():
        np.testing.assert_allclose(b.extras[name], x, rtol=0,
                                   atol=atol * max(1.0, np.nanmax(np.abs(x))), err_msg=name)


@pytest.mark.parametrize("change", FUZZY_VARIANTS, ids=range(len(FUZZY_VARIANTS)))
def test_the_fuzzy_smc_kernel_is_the_python_law(change):
    """Estimator bank, adaptation, projection, sigma-modification, the qdd filter and
    lambda tuning in the kernel, held to the numpy loop's law to 1e-12."""
    scenario = fuzzy_scenario(change)
    setup = runner.build_batch([scenario])
    assert setup.controller.kernel_law() is not None
    a, b = both_engines([scenario])
    assert_same(a, b)
    assert_same_extras(a, b)
    if change.get("theta_max") == 2.0:
        assert np.nanmax(b.extras["theta_norm"]) > 2.0  # many consequents at the box


def test_a_fuzzy_batch_in_the_kernel_equals_its_members_alone():
    scenarios = [fuzzy_scenario(c, duration=0.5, seed=i)
                 for i, c in enumerate(FUZZY_VARIANTS[:2] * 2)]
    scenarios = [s for s in scenarios if s.controller.model_free is False]
    batch = both_engines(scenarios)[1]
    for i, s in enumerate(scenarios):
        alone = both_engines([s])[1]
        np.testing.assert_array_equal(batch.q[:, i], alone.q[:, 0])
        np.testing.assert_array_equal(batch.extras["F"][:, i], alone.extras["F"][:, 0])


@pytest.mark.parametrize("change", FUZZY_VARIANTS, ids=range(len(FUZZY_VARIANTS)))
def test_every_fuzzy_variant_in_lanes_is_its_runs_alone(change):
    """A block of lanes (the estimator bank's lane loops) against each run alone (a block
    of one, the bank run estimator by estimator): the same bits, series and signals, for
    every variant (decay, projection, no adaptation, other partitions, no estimators,
    tuning)."""
    from pumactl.plant.lanes import MIN_LANES

    scenarios = [fuzzy_scenario(change, duration=0.4, seed=i) for i in range(MIN_LANES + 1)]
    batch = runner.run_batch(scenarios, threads=1).result  # one block of MIN_LANES + 1
    for i in (0, 4, MIN_LANES):
        alone = runner.run_batch([scenarios[i]]).result
        for name in ("q", "qd", "tau", "s"):
            np.testing.assert_array_equal(getattr(batch, name)[:, i], getattr(alone, name)[:, 0],
                                          err_msg=name)
        for name, values in alone.extras.items():
            np.testing.assert_array_equal(batch.extras[name][:, i], values[:, 0],
                                          err_msg=name)


def test_lanes_that_share_one_plant_are_their_runs_alone():
    """A batch of one plant and one model (noise seeds only): the sparse terms keep one
    row of weights, every lane reads that column, and each run is the same bits as alone
    (the scalar step) and as in a batch whose plants differ elsewhere (its own column)."""
    from pumactl.plant.compiled import sparse
    from pumactl.plant.lanes import MIN_LANES

    def scenario(i, box=False):
        plant = {"uncertainty": {"mode": "uniform", "seed": 1}} if box else {}
        return spec.from_dict({"seed": i, "sim": {"duration": 0.4}, "plant": plant,
                               "disturbance": {"type": "band_limited_noise"}})

    same = [scenario(i) for i in range(MIN_LANES + 1)]
    setup = runner.build_batch(same)
    assert setup.plant.coefficients.shape[0] == len(same)  # a plant per run, all equal
    assert sparse(setup.plant.coefficients)[2].shape[0] == 1
    assert sparse(setup.model.coefficients)[2].shape[0] == 1
    mixed_setup = runner.build_batch([*same, scenario(0, box=True)])
    assert sparse(mixed_setup.plant.coefficients)[2].shape[0] == len(same) + 1
    batch = runner.run_batch(same, threads=1).result  # one block of lanes, one column
    # the same runs beside one with another plant: each lane reads its own column
    mixed = runner.run_batch([*same, scenario(0, box=True)], threads=1).result
    for i in (0, 3, MIN_LANES):
        alone = runner.run_batch([same[i]]).result
        for name in ("q", "qd", "tau", "s"):
            a = getattr(alone, name)[:, 0]
            np.testing.assert_array_equal(getattr(batch, name)[:, i], a, err_msg=name)
            np.testing.assert_array_equal(getattr(mixed, name)[:, i], a, err_msg=name)


@pytest.mark.parametrize("kind", ["smc", "boundary_layer"])
def test_lambda_tuning_of_the_fixed_laws_in_the_kernel(kind):
    data = {"controller": {"type": kind, "tuning": {"enabled": True, "rate": 100,
                                                     "lambda_min": [1, 2, 2]}},
            "sim": {"duration": 1.0}, "disturbance": {"type": "band_limited_noise"}}
    a, b = both_engines([spec.from_dict(data)])
    assert_same(a, b)
    assert_same_extras(a, b)
    assert not np.allclose(b.extras["lambda"][-1, 0], b.extras["lambda"][0, 0])  # it moved


def test_a_changed_tuner_or_estimator_runs_in_python():
    from pumactl.control.tuning import LambdaTuner

    class Halving(LambdaTuner):
        def update(self, e, edot):
            return super().update(e, edot) / 2

    setup = runner.build_batch([fuzzy_scenario({"tuning": {"enabled": True}})])
    setup.controller.tuner.__class__ = Halving
    assert setup.controller.kernel_law() is None
    setup = runner.build_batch([fuzzy_scenario({})])
    setup.controller.compiled = False  # the numpy estimator asked for
    assert setup.controller.kernel_law() is None


def test_a_tuned_batch_equals_its_members_alone():
    """A batch whose members tune lambda (per-run bounds): each member is its run alone."""
    scenarios = [fuzzy_scenario({"tuning": {"enabled": True, "rate": 100,
                                            "lambda_min": [1, 2, 2 + i]}}, duration=0.5, seed=i)
                 for i in range(3)]
    batch = both_engines(scenarios)
    for i, s in enumerate(scenarios):
        alone = both_engines([s])
        for engine in (0, 1):
            np.testing.assert_array_equal(batch[engine].extras["lambda"][:, i],
                                          alone[engine].extras["lambda"][:, 0])
            np.testing.assert_array_equal(batch[engine].q[:, i], alone[engine].q[:, 0])


# --- the plant in SIMD lanes (pumactl.plant.lanes) ---------------------------------------

def _lane_states(rng, W):
    """Angles where the reduction is hardest: near multiples of pi/2, large, beyond the
    reduced range, and ordinary ones."""
    q = rng.uniform(-4, 4, (3, W))
    q[1, 0::4] = np.pi / 2 * rng.integers(-8, 9, q[1, 0::4].shape) + rng.uniform(-1e-9, 1e-9)
    q[2, 1::4] = rng.uniform(-1e6, 1e6, q[2, 1::4].shape)
    return q, rng.uniform(-3, 3, (3, W)), rng.uniform(-100, 100, (3, W))


@pytest.mark.parametrize("friction", [False, True])
@pytest.mark.parametrize("W", [None, 5])   # None: the host's width
def test_the_laned_plant_is_the_scalar_plant_bit_for_bit(friction, W):
    from pumactl.plant import lanes
    from pumactl.plant.puma560 import Puma560

    W = W or lanes.LANES
    rng = np.random.default_rng(11)
    pk, pj, pw = plant_compiled.sparse(Puma560().coefficients)
    w = np.ascontiguousarray(pw[0][:, None] * rng.uniform(0.8, 1.2, (1, W)))  # per lane
    visc, coul = rng.uniform(0, 2, (3, W)), rng.uniform(0, 1, (3, W))
    q, v, tau = _lane_states(rng, W)
    q[1, -1] = np.nan  # a NaN lane stays NaN and touches no other lane
    ql, vl = q.copy(), v.copy()
    lanes.rk4_period_lanes(ql, vl, np.ascontiguousarray(tau), 2, 5e-4, pk, pj, w,
                           np.ascontiguousarray(visc), np.ascontiguousarray(coul), 0.01,
                           friction, *lanes.lane_scratch(W))
    scratch = plant_compiled.rk4_scratch()
    for lane in range(W):
        qs, vs = q[:, lane].copy(), v[:, lane].copy()
        plant_compiled.rk4_period(qs, vs, tau[:, lane].copy(), 2, 5e-4, pk, pj,
                                  np.ascontiguousarray(w[:, lane]), visc[:, lane].copy(),
                                  coul[:, lane].copy(), 0.01, friction, *scratch)
        np.testing.assert_array_equal(ql[:, lane], qs, err_msg=str(lane))
        np.testing.assert_array_equal(vl[:, lane], vs, err_msg=str(lane))
    assert np.isnan(ql[:, -1]).all() and np.isfinite(ql[:, :-1]).all()


def _laned_batch(n, controller=None):
    """n runs that differ in plant, noise and start."""
    out = []
    for i in range(n):
        data = {"seed": i, "sim": {"duration": 0.3, "q0": [0.01 * i, 0.0, -0.01 * i]},
                "plant": {"uncertainty": {"mode": "uniform", "seed": i}},
                "disturbance": {"type": "band_limited_noise"}}
        if controller:
            data["controller"] = dict(controller)
        if i == 5:  # one run diverges mid-block
            gain = "W" if controller else "K"  # the switching gain
            data["controller"] = {**data.get("controller", {}), gain: 1.0e7}
        out.append(spec.from_dict(data))
    return out


@pytest.mark.parametrize("controller", [None, {"type": "fuzzy_smc", "lambda": [3, 6, 6],
                                               "KD": 30, "W": 30, "phi": 0.1}])
def test_a_laned_batch_is_its_runs_alone_and_the_numpy_loop(controller):
    """A batch that runs in lanes (more runs than one block takes, in blocks of unequal
    widths, one run diverging): every run is the same bits alone (a block of one, the
    scalar plant step) and reversed, series and streamed metrics, and the numpy loop to
    1e-12."""
    from pumactl.plant.lanes import LANES

    n = LANES + LANES // 2 + 3
    scenarios = _laned_batch(n, controller)
    numpy_result, batch = both_engines(scenarios)
    assert_same(numpy_result, batch)
    assert batch.status[5] == "diverged" and (batch.status != "diverged").sum() == n - 1
    reversed_ = both_engines(scenarios[::-1])[1]
    streamed = runner.run_batch(scenarios, keep_series=False)
    streamed_reversed = runner.run_batch(scenarios[::-1], keep_series=False)
    for i in (0, 1, 5, LANES - 1, LANES, n - 4, n - 1):
        mine = runner.run_scenario(scenarios[i]).metrics.for_run(0)
        assert streamed.metrics.for_run(i) == mine, i
        assert streamed_reversed.metrics.for_run(n - 1 - i) == mine, i
        alone = both_engines([scenarios[i]])[1]
        for name in ("q", "qd", "tau", "s"):
            a = getattr(alone, name)[:, 0]
            np.testing.assert_array_equal(getattr(batch, name)[:, i], a, err_msg=name)
            np.testing.assert_array_equal(getattr(reversed_, name)[:, n - 1 - i], a,
                                          err_msg=name)
