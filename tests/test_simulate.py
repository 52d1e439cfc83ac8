"""The closed loop: accuracy against solve_ivp, tracking, noise, divergence, batches."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import spec
from pumactl.batch import runner
from pumactl.sim.loop import simulate

from .conftest import CONFIGS


def run(path=None, **sections):
    data = spec.read_yaml(CONFIGS / path) if path else {}
    for key, value in sections.items():
        data.setdefault(key, {}).update(value)
    return runner.run_scenario(spec.from_dict(data))


@pytest.mark.slow  # solve_ivp at rtol 1e-10
@pytest.mark.parametrize("name", ["step_noise.yaml"])  # the noisy one: the harder case
def test_rk4_agrees_with_solve_ivp(name):
    # The full 10 s scenarios; solve_ivp (DOP853, rtol 1e-10, atol 1e-12)
    # restarted at every 1 ms sample is the reference. RK4 runs in the
    # default engine (the compiled kernel where numba is present).
    fixed = run(name)
    reference = run(name, sim={"integrator": "solve_ivp"})
    err = np.abs(fixed.result.q - reference.result.q).max()
    assert err < 1e-6  # measured: about 2e-12 rad on both


def test_boundary_layer_smc_tracks_the_step():
    out = run("step.yaml")
    assert out.metrics.status[0] == "ok"
    assert np.all(np.abs(out.metrics.joints["ss_error"][0]) < 1e-3)
    assert np.all(np.abs(out.metrics.joints["ss_error_final"][0]) < 1e-3)


def test_noise_shows_in_the_metrics():
    clean, noisy = run("step.yaml"), run("step_noise.yaml")
    assert noisy.metrics.status[0] == "ok"
    c, n = clean.metrics.joints, noisy.metrics.joints
    # the disturbance leaves a steady error of a few mrad and a busy torque
    assert np.all(n["ss_rms_error"][0] > 100 * np.maximum(c["ss_rms_error"][0], 1e-6))
    assert np.all(n["ss_rms_error"][0] > 1e-3)
    assert np.all(n["tv_rate"][0] > 10 * c["tv_rate"][0])
    # and the recorded disturbance is the configured one: sd 0.4 x 37.2 N m
    d = noisy.result.disturbance[:, 0]
    assert 5 < d.std() < 30


def test_a_diverging_run_is_reported_not_raised():
    # Classical SMC with a huge switching gain, sampled at 20 Hz: the sampled loop blows up.
    out = run(controller={"type": "smc", "K": 1.0e4, "rate": 20.0}, sim={"duration": 5.0})
    r = out.result
    assert r.status[0] == "diverged"
    assert 0 < r.diverged_time[0] < 5.0 and r.diverged_joint[0] in (1, 2, 3)
    k = r.valid[0]
    assert np.isfinite(r.q[:k]).all() and np.isnan(r.q[k:]).all()
    assert out.metrics.for_run(0)["status"] == "diverged"


def test_same_seed_same_result_and_another_seed_differs():
    a = run("step_noise.yaml", sim={"duration": 1.0})
    b = run("step_noise.yaml", sim={"duration": 1.0})
    np.testing.assert_array_equal(a.result.q, b.result.q)
    c = runner.run_scenario(spec.from_dict({**spec.read_yaml(CONFIGS / "step_noise.yaml"),
                                              "seed": 1, "sim": {"duration": 1.0}}))
    assert not np.array_equal(a.result.q, c.result.q)


def test_batch_members_equal_single_runs():
    # Three copies of a run with per-member initial positions in one batch
    setup = runner.build(spec.from_dict({"sim": {"duration": 0.5}}))
    q0 = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.3], [0.5, 0.5, -0.5]])
    from pumactl.sim.disturbances import Disturbance
    dist = Disturbance("none", np.zeros((1, 3, 3)), setup.disturbance.index, np.zeros((3, 3)))
    batch = simulate(setup.plant, setup.controller, setup.reference, dist, setup.settings,
                     q0, np.zeros((3, 3)))
    for i in range(3):
        single = simulate(setup.plant, setup.controller, setup.reference, setup.disturbance,
                          setup.settings, q0[i:i + 1], np.zeros((1, 3)))
        np.testing.assert_allclose(batch.q[:, i], single.q[:, 0], rtol=0, atol=1e-12)


def test_torque_limit_and_friction_options():
    limited = run("step.yaml", plant={"torque_limit": [20, 20, 20]}, sim={"duration": 1.0})
    assert np.nanmax(np.abs(limited.result.tau)) <= 20.0 + 1e-12
    free = run("step.yaml", sim={"duration": 1.0})
    assert np.nanmax(np.abs(free.result.tau)) > 20.0
    rubbing = run("step.yaml", plant={"viscous": 5.0, "coulomb": 2.0}, sim={"duration": 1.0})
    assert not np.allclose(rubbing.result.q, free.result.q)


def test_perturbed_plant_is_recorded_and_model_stays_nominal():
    out = run("step.yaml", plant={"uncertainty": {"mode": "uniform"}}, sim={"duration": 0.2})
    from pumactl.plant.params import NOMINAL
    assert not np.allclose(out.setup.plant.params.values, NOMINAL)
    np.testing.assert_array_equal(out.setup.model.params.values, NOMINAL)
    exact = run("step.yaml", plant={"uncertainty": {"mode": "corner"}},
                controller={"model": {"mode": "plant"}}, sim={"duration": 0.2})
    np.testing.assert_array_equal(exact.setup.model.params.values,
                                  exact.setup.plant.params.values)


def test_disturbance_injection_points():
    torque = run("step_noise.yaml", sim={"duration": 1.0})
    assert torque.result.inject == "torque"
    # Position noise: A defaults to the step (1 rad); 1 % of it, 10 mrad sd
    position = run("step_noise.yaml", sim={"duration": 1.0},
                   disturbance={"inject": "position", "amplitude": None,
                                "relative_amplitude": 0.01})
    assert position.result.inject == "position"
    np.testing.assert_allclose(position.setup.disturbance.sigma[0], 0.01)
    assert position.metrics.status[0] == "ok"
    # the measured position is noisy, the true one is not: q stays smooth
    clean = run("step.yaml", sim={"duration": 1.0})
    assert not np.allclose(position.result.q, clean.result.q)
