"""Control laws at chosen states, against their formulas."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import control as controllers
from pumactl.plant import Puma560
from pumactl.spec import from_dict

Q = np.array([[0.2, -0.4, 0.9]])
QD = np.array([[0.5, -0.3, 0.2]])
REF = (np.array([0.3, -0.5, 1.0]), np.array([0.1, 0.0, -0.1]), np.array([0.0, 0.2, 0.0]))


def make(spec: dict):
    return controllers.make(from_dict({"controller": spec}).controller, Puma560())


def slotine_li_terms(plant, lam):
    e = Q - REF[0]
    edot = QD - REF[1]
    s = edot + lam * e
    qd_r = REF[1] - lam * e
    qdd_r = REF[2] - lam * edot
    tau_eq = (plant.inertia(Q[0]) @ qdd_r[0] + plant.coriolis_matrix(Q[0], QD[0]) @ qd_r[0]
              + plant.gravity(Q[0]))
    return s[0], tau_eq


def test_boundary_layer_smc_formula():
    ctrl = make({"type": "boundary_layer", "lambda": [3, 6, 6], "K": 30, "phi": 0.1, "A": 30})
    ctrl.reset(1)
    out = ctrl.step(0.0, Q, QD, *REF)
    s, tau_eq = slotine_li_terms(Puma560(), np.array([3.0, 6.0, 6.0]))
    expected = tau_eq - 30 * s - 30 * np.clip(s / 0.1, -1, 1)
    np.testing.assert_allclose(out.s[0], s, rtol=1e-14)
    np.testing.assert_allclose(out.tau[0], expected, rtol=1e-12)


def test_classical_smc_uses_sign():
    ctrl = make({"type": "smc", "lambda": 2, "K": 10, "A": 0})
    ctrl.reset(1)
    out = ctrl.step(0.0, Q, QD, *REF)
    s, tau_eq = slotine_li_terms(Puma560(), np.full(3, 2.0))
    np.testing.assert_allclose(out.tau[0], tau_eq - 10 * np.sign(s), rtol=1e-12)


def test_boundary_layer_is_linear_inside_and_sign_outside():
    ctrl = make({"type": "boundary_layer", "phi": 0.1})
    s = np.array([[-1.0, 0.05, 0.2]])
    np.testing.assert_allclose(ctrl.switching(s), [[-1.0, 0.5, 1.0]])


def test_pd_gravity_holds_the_arm_at_rest_on_target():
    ctrl = make({"type": "pd_gravity"})
    ctrl.reset(1)
    q = REF[0][None, :]
    out = ctrl.step(0.0, q, np.zeros((1, 3)), REF[0], np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(out.tau[0], Puma560().gravity(REF[0]), rtol=1e-14)


def test_computed_torque_linearises_the_error_dynamics():
    plant = Puma560()
    ctrl = make({"type": "computed_torque", "Kp": 100, "Kd": 20})
    ctrl.reset(1)
    out = ctrl.step(0.0, Q, QD, *REF)
    qdd = plant.accel(Q, QD, out.tau)
    e, edot = Q - REF[0], QD - REF[1]
    eddot = qdd - REF[2]
    np.testing.assert_allclose(eddot + 20 * edot + 100 * e, 0.0, atol=1e-10)


def test_difference_velocity_is_a_backward_difference():
    ctrl = make({"type": "boundary_layer", "velocity": "difference", "rate": 1000})
    ctrl.reset(1)
    zero = np.zeros(3)
    first = ctrl.step(0.0, Q, QD, Q[0], zero, zero)
    assert np.allclose(first.s, 0.0)  # the first sample assumes rest, and e = 0
    q_next = Q + 1e-3 * np.array([[1.0, 2.0, 3.0]])
    out = ctrl.step(1e-3, q_next, QD, q_next[0], zero, zero)
    np.testing.assert_allclose(out.s[0], [1.0, 2.0, 3.0], rtol=1e-9)


def test_per_joint_gains_over_a_batch():
    ctrl = controllers.SlidingModeController(lambda_=np.array([[1, 1, 1], [2, 2, 2.0]]), K=1,
                                             A=0, model=Puma560(), rate=1000,
                                             velocity="measured")
    ctrl.reset(2)
    out = ctrl.step(0.0, np.repeat(Q, 2, 0), np.repeat(QD, 2, 0), *REF)
    assert out.tau.shape == (2, 3)
    assert not np.allclose(out.s[0], out.s[1])
    with pytest.raises(ValueError, match="scalar, 3 values"):
        controllers.SlidingModeController(lambda_=[1, 2], K=1, A=0, model=Puma560(),
                                          rate=1000, velocity="measured")
