"""Metrics on synthetic signals whose values are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.analysis.metrics import DEFINITIONS, compute
from pumactl.sim.loop import SimResult
from pumactl.spec import MetricsSpec

RATE = 1000.0


def result(t, q, q_d=None, tau=None, s=None) -> SimResult:
    T = len(t)
    q = q.reshape(T, 1, 3)
    zeros = np.zeros_like(q)
    return SimResult(
        t=t, q=q, qd=zeros, q_d=np.zeros((T, 3)) if q_d is None else q_d, qd_d=np.zeros((T, 3)),
        tau=zeros if tau is None else tau.reshape(T, 1, 3),
        s=zeros if s is None else s.reshape(T, 1, 3), disturbance=zeros, inject="none",
        status=np.array(["ok"]), diverged_time=np.array([np.nan]),
        diverged_joint=np.array([0]), valid=np.array([T]))


def grid(duration=10.0):
    return np.arange(int(duration * RATE) + 1) / RATE


def test_constant_error():
    t = grid()
    q = np.tile([0.1, -0.2, 0.0], (len(t), 1))
    m = compute(result(t, q), MetricsSpec(), None)
    j = m.joints
    np.testing.assert_allclose(j["ss_error"][0], [0.1, -0.2, 0.0])
    np.testing.assert_allclose(j["rms_error"][0], [0.1, 0.2, 0.0])
    np.testing.assert_allclose(j["ss_rms_error"][0], [0.1, 0.2, 0.0])
    # left Riemann sums over 10,001 samples of width 1 ms
    np.testing.assert_allclose(j["iae"][0], [0.1 * 10.001, 0.2 * 10.001, 0.0])
    np.testing.assert_allclose(j["ise"][0], [0.01 * 10.001, 0.04 * 10.001, 0.0])
    np.testing.assert_allclose(m.rms_error[0], np.sqrt((0.01 + 0.04) / 3))
    assert np.isnan(j["overshoot"]).all()  # no step given


def test_step_response_metrics_of_a_known_curve():
    # q = 1 - (1 + t/T) exp(-t/T) ... replaced by a first-order lag 1 - exp(-t/T),
    # whose 10-90 % rise time is T ln 9 and 2 % settling time T ln 50.
    t = grid()
    T = 0.5
    x = 1 - np.exp(-t / T)
    q = np.column_stack([x, 2 * x, 1.05 - 0.05 * np.exp(-t)])  # joint 3 overshoots to 5 %
    m = compute(result(t, q, q_d=np.tile([1.0, 2.0, 1.0], (len(t), 1))), MetricsSpec(),
                (np.zeros(3), np.array([1.0, 2.0, 1.0]), 0.0))
    j = m.joints
    np.testing.assert_allclose(j["rise_time"][0, :2], T * np.log(9), atol=2e-3)
    np.testing.assert_allclose(j["settling_time"][0, :2], T * np.log(50), atol=2e-3)
    assert j["overshoot"][0, 0] == pytest.approx(0.0, abs=1e-9)
    # peak at the end of the window: 100 * 0.05 (1 - exp(-10))
    assert j["overshoot"][0, 2] == pytest.approx(5.0 * (1 - np.exp(-10)), rel=1e-9)
    assert np.isnan(j["settling_time"][0, 2])  # 5 % off forever: never settles in 2 %


def test_step_metrics_are_nan_for_a_joint_that_does_not_move():
    t = grid(1.0)
    q = np.zeros((len(t), 3))
    m = compute(result(t, q), MetricsSpec(), (np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.0))
    assert np.isnan(m.joints["rise_time"][0, 1:]).all()


def test_high_frequency_rms_sees_only_content_above_the_cutoff():
    t = grid(4.0)
    tau = np.column_stack([3.0 * np.sin(2 * np.pi * 100 * t),   # above 50 Hz
                           3.0 * np.sin(2 * np.pi * 5 * t),     # below
                           np.full_like(t, 7.0)])               # DC
    m = compute(result(t, np.zeros((len(t), 3)), tau=tau), MetricsSpec(transient=1.0), None)
    hf = m.joints["hf_torque_rms"][0]
    assert hf[0] == pytest.approx(3 / np.sqrt(2), rel=1e-6)
    # the Hann window keeps 5 Hz from leaking past 50 Hz: under 1e-6 of its RMS
    assert hf[1] < 1e-6 * 3 / np.sqrt(2) and hf[2] < 1e-9


def test_total_variation_and_sign_changes():
    t = grid(3.0)
    square = np.where(np.floor(t * 10) % 2 == 0, 1.0, -1.0)  # 5 Hz square wave, 10 flips/s
    s = np.column_stack([square, np.zeros_like(t), np.abs(square)])
    tau = np.column_stack([square, np.zeros_like(t), np.zeros_like(t)])
    m = compute(result(t, np.zeros((len(t), 3)), tau=tau, s=s), MetricsSpec(transient=1.0),
                None)
    # between t = 1 and 3 s: 20 flips of size 2 -> TV 40 over 2 s
    assert m.joints["tv_rate"][0, 0] == pytest.approx(20.0)
    np.testing.assert_allclose(m.joints["s_sign_change_rate"][0], [10.0, 0.0, 0.0])


def test_peak_torque_is_the_largest_applied_magnitude():
    t = grid(1.0)
    tau = np.column_stack([np.sin(2 * np.pi * t), -3.0 * t, np.zeros_like(t)])
    tau[-1] = [50.0, 50.0, 50.0]  # the last sample is never applied (held over [t_k, t_k+1))
    m = compute(result(t, np.zeros((len(t), 3)), tau=tau), MetricsSpec(), None)
    np.testing.assert_allclose(m.joints["peak_torque"][0], [1.0, 3.0 * t[-2], 0.0], atol=1e-12)


def test_sign_changes_skip_zeros():
    t = grid(2.0)
    s1 = np.zeros_like(t)
    s1[1500:1510] = 1.0
    s1[1600:1610] = -1.0  # one change, with zeros between
    s1[1700:1710] = -1.0  # same side again: no change
    s = np.column_stack([s1, s1, s1])
    m = compute(result(t, np.zeros((len(t), 3)), s=s), MetricsSpec(transient=1.0), None)
    np.testing.assert_allclose(m.joints["s_sign_change_rate"][0], 1.0)


def test_every_metric_is_defined_and_nan_becomes_null():
    t = grid(1.0)
    q = np.zeros((len(t), 3))
    q[500:] = np.nan  # a run that diverged half-way
    m = compute(result(t, q), MetricsSpec(), (np.zeros(3), np.ones(3), 0.0))
    assert set(m.joints) == set(DEFINITIONS)
    record = m.for_run(0)
    assert record["joints"]["ss_error"] == [None, None, None]
    assert record["rms_error"] is None
