"""One code path for one run and many: every batch member equals its run alone."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import spec
from pumactl.batch import runner

from .conftest import CONFIGS


def variants(n_seconds: float = 2.0) -> list[spec.Scenario]:
    base = spec.read_yaml(CONFIGS / "step_noise.yaml")
    base["sim"] = {"duration": n_seconds}
    changes = [
        {},
        {"seed": 7},
        {"controller": {"K": 100, "lambda": [5, 8, 8], "phi": 0.05}},
        {"plant": {"uncertainty": {"mode": "uniform", "seed": 3}}},
        {"plant": {"uncertainty": {"mode": "corner", "corner": "lower"}},
         "controller": {"model": {"mode": "scale", "scale": 1.1}}},
        {"trajectory": {"final": [0.5, -0.5, 1.5]}, "sim": {"q0": [0.1, 0.0, -0.1]}},
        {"disturbance": {"relative_amplitude": 0.1, "joints": [True, False, True]}},
    ]
    out = []
    for change in changes:
        data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
        for key, value in change.items():
            if isinstance(value, dict):
                data[key] = {**data.get(key, {}), **value}
            else:
                data[key] = value
        out.append(spec.from_dict(data))
    return out


def test_every_batch_member_equals_the_same_scenario_alone():
    scenarios = variants()
    batch = runner.run_batch(scenarios)
    assert batch.result.q.shape[1] == len(scenarios)
    for i, scenario in enumerate(scenarios):
        alone = runner.run_scenario(scenario)
        for name in ("q", "qd", "tau", "s", "disturbance"):
            np.testing.assert_allclose(getattr(batch.result, name)[:, i],
                                       getattr(alone.result, name)[:, 0], rtol=0, atol=1e-12,
                                       err_msg=f"member {i}, {name}")
        for name, values in alone.metrics.joints.items():
            np.testing.assert_allclose(batch.metrics.joints[name][i], values[0], rtol=1e-9,
                                       atol=1e-12, equal_nan=True, err_msg=name)


def test_a_diverging_member_does_not_stop_the_others():
    good = spec.from_dict({"sim": {"duration": 2.0}, "controller": {"type": "smc"}})
    wild = spec.from_dict({"sim": {"duration": 2.0},
                             "controller": {"type": "smc", "K": 1.0e6}})
    # The same law at 1 kHz, but K = 1e6 N m: the first kick exceeds the qd bound
    out = runner.run_batch([good, wild, good])
    assert list(out.result.status) == ["ok", "diverged", "ok"]
    assert np.isfinite(out.result.q[:, [0, 2]]).all()
    alone = runner.run_scenario(good)
    np.testing.assert_allclose(out.result.q[:, 0], alone.result.q[:, 0], atol=1e-12)
    assert out.metrics.for_run(1)["status"] == "diverged"


def test_members_must_share_the_loop_structure():
    with pytest.raises(ValueError, match="share"):
        runner.build_batch([spec.from_dict({}),
                            spec.from_dict({"controller": {"rate": 500}})])


@pytest.mark.parametrize("engine", ["auto", "numpy"])  # auto: the kernel, or the compiled plant
@pytest.mark.parametrize("controller", [{}, {"type": "fuzzy_smc"}])
def test_a_runs_bits_do_not_depend_on_its_batch(engine, controller):
    """Every recorded signal and every metric of a run is the same bits alone, in a batch,
    and at another place in the batch (what makes a resumed sweep byte-identical)."""
    scenarios = []
    for s in variants(1.0):
        data = spec.resolved_dict(s)
        data["sim"]["engine"] = engine
        if controller:
            data["controller"] = {**controller, "model": data["controller"]["model"]}
        scenarios.append(spec.from_dict(data))
    batch = runner.run_batch(scenarios)
    shuffled = runner.run_batch(scenarios[::-1])
    n = len(scenarios)
    for i, scenario in enumerate(scenarios):
        alone = runner.run_scenario(scenario)
        for name in ("q", "qd", "tau", "s"):
            a = getattr(alone.result, name)[:, 0]
            assert np.array_equal(getattr(batch.result, name)[:, i], a), (i, name)
            assert np.array_equal(getattr(shuffled.result, name)[:, n - 1 - i], a), (i, name)
        mine = alone.metrics.for_run(0)
        assert batch.metrics.for_run(i) == mine, i
        assert shuffled.metrics.for_run(n - 1 - i) == mine, i
