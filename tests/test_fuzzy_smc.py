"""The adaptive fuzzy-estimator SMC: estimator engines, adaptation, Lyapunov, tuning."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import control as controllers
from pumactl.batch import runner
from pumactl.plant import Puma560
from pumactl.sim import kernel
from pumactl.spec import from_dict


def make(spec: dict, n: int):
    ctrl = controllers.make(from_dict({"controller": {"type": "fuzzy_smc",
                                                             **spec}}).controller, Puma560())
    ctrl.reset(n)
    return ctrl


def drive(ctrl, steps: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    n = ctrl.theta.shape[0]
    outs = []
    for _ in range(steps):
        q = rng.uniform(-4, 4, (n, 3))  # beyond the universe too: the shoulder sets
        x = rng.uniform(-80, 80, (n, ctrl.theta.shape[1], 3))
        s = rng.uniform(0.0, 0.3, (n, 3))  # one sign: theta drifts into the box
        outs.append(ctrl.estimate(q, x, s))
    return outs


@pytest.mark.parametrize(("sigma", "fuzzy"), [
    (0.0, {}), (0.05, {}),  # sigma Gamma dt < 1: a stable decay
    (0.0, {"q_sets": 3, "x_sets": 6}),
])
def test_estimator_engines_agree(sigma, fuzzy):
    """Dense numpy (eq. 83 over all rules), sparse numpy (4 active rules), and compiled."""
    engines = {}
    for name in ("dense", "sparse", "compiled"):
        ctrl = make({"sigma": sigma, "Gamma": 5000, "theta_max": 5.0, "fuzzy": fuzzy}, n=4)
        ctrl._sparse = name != "dense"
        ctrl.compiled = name == "compiled"
        engines[name] = (drive(ctrl, 200), ctrl.theta.copy())
    if not kernel.available():
        engines.pop("compiled")
    ref_F, ref_theta = engines["dense"]
    if sigma == 0:
        assert np.abs(ref_theta).max() == pytest.approx(5.0)  # the box was reached
    for name, (F, theta) in engines.items():
        np.testing.assert_allclose(np.array(F), np.array(ref_F), atol=1e-12, err_msg=name)
        np.testing.assert_allclose(theta, ref_theta, atol=1e-12, err_msg=name)


def test_rule_count_per_joint():
    ctrl = make({"fuzzy": {"sets": 5}}, n=1)
    assert ctrl.rules_per_joint() == {"F1": 25, "F2": 25, "F3": 25}
    ctrl = make({"fuzzy": {"sets": 3}, "estimators": ["F1"]}, n=1)
    assert ctrl.rules_per_joint() == {"F1": 9}
    ctrl = make({"fuzzy": {"q_sets": 3, "x_sets": 7}, "estimators": ["F1", "F3"]}, n=2)
    assert ctrl.rules_per_joint() == {"F1": 21, "F3": 21}
    assert ctrl.theta.shape == (2, 2, 3, 21)


def scenario(**controller):
    return from_dict({
        "plant": {"uncertainty": {"mode": "corner", "corner": "upper"}},
        "controller": {"type": "fuzzy_smc", "model_free": True, **controller},
        "sim": {"duration": 6.0}})


def test_adaptation_reduces_the_tracking_error_on_a_perturbed_plant():
    adapted = runner.run_scenario(scenario(adapt=True)).metrics
    frozen = runner.run_scenario(scenario(adapt=False)).metrics
    assert adapted.status[0] == frozen.status[0] == "ok"
    a, f = adapted.joints["ss_rms_error"][0], frozen.joints["ss_rms_error"][0]
    # Frozen, the model-free law holds gravity with K_D s + W sat(s/phi) only:
    # a steady error of about 1.3e-2 rad on joint 2. Adapted, F learns it
    # (measured 2.6e-5). Joint 1 carries no gravity; there the adapted law
    # still unlearns its transient at 6 s (about 1e-3 rad).
    assert f[1] > 5e-3 and a[1] < 0.01 * f[1]
    assert np.linalg.norm(a) < 0.2 * np.linalg.norm(f)
    assert adapted.rms_error[0] < frozen.rms_error[0]


def test_lyapunov_function_is_non_increasing_when_the_ideal_parameters_are_known():
    """Exact model (plant = model), so Delta F = 0 and theta* = 0 with no
    approximation error: V = 1/2 s^T M s + sum_j |theta_j|^2 / (2 Gamma_j) must not
    grow (eqs. 96-103: Vdot = -s^T K_D s - s^T W sat(s/phi) <= 0). Sampled at
    10 kHz, the discrete V may only rise by a rounding-sized amount."""
    gamma = np.array([40.0, 60.0, 80.0])
    s = from_dict({
        "controller": {"type": "fuzzy_smc", "Gamma": gamma.tolist(), "rate": 10000,
                       "model": {"mode": "plant"}},
        "plant": {"uncertainty": {"mode": "uniform", "seed": 4}},
        "trajectory": {"type": "quintic", "final": [0.6, -0.4, 0.5], "duration": 1.0},
        "sim": {"duration": 2.0, "engine": "numpy", "qd0": [0.5, -0.5, 0.3]}})
    out = runner.run_scenario(s)
    r = out.result
    sv = r.s[:, 0]
    M = out.setup.plant.inertia(r.q[:, 0])
    theta_sq = r.extras["theta_norm"][:, 0] ** 2
    V = 0.5 * np.einsum("ti,tij,tj->t", sv, M, sv) + (theta_sq / (2 * gamma)).sum(axis=1)
    assert theta_sq[-1].sum() > 0  # the estimator did adapt
    assert V[0] > 0.1
    rises = np.diff(V)
    assert rises.max() <= 1e-6 * V[0], rises.max()
    # V settles at the theta term: s goes to 0 and adaptation stops
    kinetic_part = 0.5 * np.einsum("i,ij,j->", sv[-1], M[-1], sv[-1])
    assert kinetic_part < 1e-3 * V[0]


def test_lambda_tuning_is_clamped_and_recorded(tmp_path):
    for kind in ("boundary_layer", "fuzzy_smc"):
        s = from_dict({"controller": {"type": kind, "tuning": {
            "enabled": True, "rate": 50, "lambda_min": [2, 4, 4], "lambda_max": [4, 8, 8]}},
            "sim": {"duration": 3.0}})
        out = runner.run_scenario(s)
        lam = out.result.extras["lambda"][:, 0]
        assert out.metrics.status[0] == "ok"
        assert np.all(lam >= [2, 4, 4]) and np.all(lam <= [4, 8, 8])
        assert not np.allclose(lam, lam[0])           # it moved
        steps = np.abs(np.diff(lam, axis=0))
        assert np.count_nonzero(steps.any(axis=1)) <= 3.0 * 50 + 1  # at most 50 Hz


def test_fuzzy_run_writes_its_signals(tmp_path):
    import subprocess
    import sys

    from .conftest import CONFIGS, ROOT
    res = subprocess.run([sys.executable, "-m", "pumactl", "run",
                          CONFIGS / "fuzzy_smc_model_free.yaml", "--out", tmp_path,
                          "--no-plots", "--set", "sim.duration=0.2"], cwd=ROOT,
                         capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
    header = next(tmp_path.glob("*/timeseries.csv")).read_text().splitlines()[0].split(",")
    assert {"F1", "F3", "theta_norm2"} <= set(header)
