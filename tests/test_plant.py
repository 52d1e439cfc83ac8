"""The PUMA 560 model against the checklist of shared/reference/puma560-akb.md."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.plant import Puma560, Puma560Params, corner, scaled, uniform_in_box
from pumactl.plant.params import NOMINAL, PARAMETER_NAMES, TOLERANCE
from pumactl.sim.loop import rk4_advance

from .conftest import random_states

H = 1e-6  # central-difference step (rad); truncation error ~H^2, round-off ~1e-10


def dM_dq(plant: Puma560, q: np.ndarray) -> np.ndarray:
    """Central-difference partial derivatives: out[..., i, j, k] = dM_ij / dq_k."""
    out = np.empty(q.shape[:-1] + (3, 3, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = H
        out[..., k] = (plant.inertia(q + dq) - plant.inertia(q - dq)) / (2 * H)
    return out


def test_inertia_at_home_matches_reference(plant):
    # Reference values at q = 0, puma560-akb.md "Conventions and reference values".
    expected = np.array([[3.928, -0.1106, -0.1344],
                         [-0.1106, 6.7735, 0.3245],
                         [-0.1344, 0.3245, 1.1625]])
    np.testing.assert_allclose(plant.inertia(np.zeros(3)), expected, atol=5e-5)


def test_gravity_at_home_matches_reference(plant):
    # puma560-akb.md: at q = 0, G = (0, -36.951, 0.249) N m.
    np.testing.assert_allclose(plant.gravity(np.zeros(3)), [0.0, -36.951, 0.249], atol=1e-9)


def test_inertia_symmetric_positive_definite(plant, rng):
    q, _ = random_states(rng, 500)
    M = plant.inertia(q)
    np.testing.assert_array_equal(M, np.swapaxes(M, -1, -2))
    assert np.linalg.eigvalsh(M).min() > 0.1  # smallest eigenvalue is about 0.8 kg m^2


def test_christoffel_symbols_match_finite_differences(plant, rng):
    q, _ = random_states(rng, 50)
    d = dM_dq(plant, q)  # d[n, i, j, k] = dM_ij/dq_k
    expected = 0.5 * (d + np.swapaxes(d, -1, -2) - np.moveaxis(d, -1, -3))
    # expected[n, i, j, k] = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)
    np.testing.assert_allclose(plant.christoffel(q), expected, atol=1e-8)


def test_coriolis_vector_is_christoffel_contraction(plant, rng):
    q, qd = random_states(rng, 50)
    d = dM_dq(plant, q)
    gamma = 0.5 * (d + np.swapaxes(d, -1, -2) - np.moveaxis(d, -1, -3))
    expected = np.einsum("nijk,nj,nk->ni", gamma, qd, qd)
    np.testing.assert_allclose(plant.coriolis(q, qd), expected, atol=1e-7)


def test_coriolis_vector_matches_reference_coefficients(plant, rng):
    # The B / C coefficient rule of the reference, evaluated from M by finite
    # differences: b_ijk = dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i, c_ij = dM_ij/dq_j - 1/2 dM_jj/dq_i.
    q, qd = random_states(rng, 20)
    d = dM_dq(plant, q)
    pairs = [(0, 1), (0, 2), (1, 2)]
    expected = np.zeros_like(qd)
    for i in range(3):
        for j, k in pairs:
            b = d[:, i, j, k] + d[:, i, k, j] - d[:, j, k, i]
            expected[:, i] += b * qd[:, j] * qd[:, k]
        for j in range(3):
            c = d[:, i, j, j] - 0.5 * d[:, j, j, i]
            expected[:, i] += c * qd[:, j] ** 2
    np.testing.assert_allclose(plant.coriolis(q, qd), expected, atol=1e-7)


def test_coriolis_matrix_times_qd_is_coriolis_vector(plant, rng):
    q, qd = random_states(rng, 100)
    C = plant.coriolis_matrix(q, qd)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", C, qd), plant.coriolis(q, qd),
                               atol=1e-12)


def test_mdot_minus_2c_is_skew_symmetric(plant, rng):
    q, qd = random_states(rng, 100)
    Mdot = np.einsum("nijk,nk->nij", dM_dq(plant, q), qd)
    S = Mdot - 2 * plant.coriolis_matrix(q, qd)
    np.testing.assert_allclose(S + np.swapaxes(S, -1, -2), 0.0, atol=1e-7)
    # and a non-trivial S: the property is not met by S = 0
    assert np.abs(S).max() > 0.1


def test_gravity_is_a_gradient(plant, rng):
    q, _ = random_states(rng, 50)
    J = np.empty((50, 3, 3))
    dV = np.empty((50, 3))
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = H
        J[:, :, j] = (plant.gravity(q + dq) - plant.gravity(q - dq)) / (2 * H)
        dV[:, j] = (plant.potential(q + dq) - plant.potential(q - dq)) / (2 * H)
    np.testing.assert_allclose(J, np.swapaxes(J, -1, -2), atol=1e-7)
    np.testing.assert_allclose(dV, plant.gravity(q), atol=1e-7)
    assert np.all(plant.gravity(q)[:, 0] == 0)  # G1 = 0


def test_accel_solves_the_equation_of_motion(plant, rng):
    q, qd = random_states(rng, 200)
    tau = rng.uniform(-50, 50, (200, 3))
    qdd = plant.accel(q, qd, tau)
    residual = (np.einsum("nij,nj->ni", plant.inertia(q), qdd) + plant.coriolis(q, qd)
                + plant.gravity(q) - tau)
    np.testing.assert_allclose(residual, 0.0, atol=1e-10)


def test_free_motion_conserves_energy(plant):
    # Free motion with gravity, tau = 0, from a state with real motion in every
    # joint. Drift is relative to the peak kinetic energy, which (unlike E
    # itself) does not depend on the arbitrary zero of the potential.
    q, qd = np.array([[0.3, -0.5, 0.8]]), np.array([[1.0, -1.5, 2.0]])
    advance = rk4_advance(plant, 1e-3, substeps=4)  # tight: h = 0.25 ms
    tau = np.zeros((1, 3))
    energies, kinetic = [], []
    for k in range(3000):  # 3 s
        energies.append(plant.energy(q, qd)[0])
        kinetic.append(plant.energy(q, qd)[0] - plant.potential(q)[0])
        q, qd = advance(k * 1e-3, q, qd, tau)
    drift = (max(energies) - min(energies)) / max(kinetic)
    assert max(kinetic) > 1.0  # J: the test exercises real motion
    assert drift < 1e-8


def test_friction_is_off_by_default_and_dissipates_when_on():
    q, qd = np.array([[0.3, -0.5, 0.8]]), np.array([[1.0, -1.5, 2.0]])
    assert not Puma560().has_friction
    damped = Puma560(viscous=np.array([2.0, 2.0, 2.0]), coulomb=np.array([1.0, 1.0, 1.0]))
    advance = rk4_advance(damped, 1e-3, substeps=1)
    energies = []
    for k in range(1000):
        energies.append(damped.energy(q, qd)[0])
        q, qd = advance(k * 1e-3, q, qd, np.zeros((1, 3)))
    assert np.all(np.diff(energies) < 1e-12)
    assert energies[-1] < energies[0] - 1.0


def test_single_state_shapes(plant):
    q, qd = np.array([0.1, 0.2, 0.3]), np.array([0.4, 0.5, 0.6])
    assert plant.inertia(q).shape == (3, 3)
    assert plant.coriolis(q, qd).shape == (3,)
    assert plant.coriolis_matrix(q, qd).shape == (3, 3)
    assert plant.gravity(q).shape == (3,)
    assert plant.accel(q, qd, np.zeros(3)).shape == (3,)
    assert plant.energy(q, qd).shape == ()
    assert plant.inertia(np.zeros((4, 5, 3))).shape == (4, 5, 3, 3)
    with pytest.raises(ValueError, match="length 3"):
        plant.inertia(np.zeros(6))


def test_batched_parameters_equal_separate_plants(rng):
    params = uniform_in_box(rng, 4)
    batch = Puma560(params)
    q, qd = random_states(rng, 4)
    tau = rng.uniform(-20, 20, (4, 3))
    qdd = batch.accel(q, qd, tau)
    for i in range(4):
        single = Puma560(Puma560Params(params.values[i]))
        np.testing.assert_allclose(qdd[i], single.accel(q[i], qd[i], tau[i]), rtol=1e-13,
                                   atol=1e-13)


def test_uniform_draws_stay_in_the_box_and_are_seeded():
    a = uniform_in_box(np.random.default_rng(7), 1000).values
    b = uniform_in_box(np.random.default_rng(7), 1000).values
    np.testing.assert_array_equal(a, b)
    assert np.all(np.abs(a - NOMINAL) <= TOLERANCE)
    # the draws fill the box: each constant comes within 5 % of both edges
    span = (a.max(axis=0) - a.min(axis=0)) / (2 * TOLERANCE)
    assert span.min() > 0.95


def test_corners_and_scale():
    np.testing.assert_allclose(corner("upper").values, NOMINAL + TOLERANCE)
    np.testing.assert_allclose(corner("lower", fraction=0.5).values, NOMINAL - 0.5 * TOLERANCE)
    c = corner({"Im2": 1, "g1": -1}).values
    i_im2, i_g1 = PARAMETER_NAMES.index("Im2"), PARAMETER_NAMES.index("g1")
    assert c[i_im2] == pytest.approx(4.71 + 0.54) and c[i_g1] == pytest.approx(-37.2 - 0.5)
    assert np.count_nonzero(c != NOMINAL) == 2
    np.testing.assert_allclose(scaled(1.1).values, 1.1 * NOMINAL)


def test_every_corner_keeps_inertia_positive_definite(rng):
    # Random corners of the published box: the perturbed plant stays physical.
    signs = rng.choice([-1.0, 1.0], size=(200, len(NOMINAL)))
    plants = Puma560(Puma560Params(NOMINAL + signs * TOLERANCE))
    q, _ = random_states(rng, 200)
    assert np.linalg.eigvalsh(plants.inertia(q)).min() > 0.1


def test_params_reject_bad_values():
    with pytest.raises(ValueError, match="shape"):
        Puma560Params(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        Puma560Params(np.full(len(NOMINAL), np.nan))
    with pytest.raises(KeyError, match="unknown PUMA 560 parameter"):
        Puma560Params.nominal(I99=1.0)


# Values at three more poses, puma560-akb.md "Values at three more poses (nominal
# constants)", from an independent implementation; qd = (0.5, -1, 1.5) rad/s. They pin
# every s2, s3 and s23 term that the values at q = 0 leave free (a wrong I5 fails here).
POSES = [
    ((0.3, -0.7, 1.1),
     [[3.628998, -0.551602, -0.125295], [-0.551602, 7.450789, 0.663145],
      [-0.125295, 0.663145, 1.1625]],
     (0.0, -32.17756, -3.068328), (-0.027306, -0.417426, -0.270737)),
    ((-1.2, 0.9, -0.4),
     [[3.366837, 0.435499, -0.119791], [0.435499, 6.484544, 0.180022],
      [-0.119791, 0.180022, 1.1625]],
     (0.0, -26.166251, -3.841353), (1.392263, -0.135765, -0.421376)),
    ((2.0, 1.5, 2.6),
     [[2.724724, 0.770331, 0.080375], [0.770331, 7.199163, 0.537332],
      [0.080375, 0.537332, 1.1625]],
     (0.0, 5.172224, 6.786203), (-0.145303, 0.151326, 0.281864)),
]
POSE_QD = np.array([0.5, -1.0, 1.5])


@pytest.mark.parametrize(("q", "M", "G", "h"), POSES, ids=["pose1", "pose2", "pose3"])
def test_values_at_three_more_poses_match_reference(plant, q, M, G, h):
    q = np.array(q)
    # The table gives 6 or 7 significant digits: 1e-6 is its last digit.
    np.testing.assert_allclose(plant.inertia(q), M, rtol=0, atol=1e-6)
    np.testing.assert_allclose(plant.gravity(q), G, rtol=0, atol=1e-6)
    np.testing.assert_allclose(plant.coriolis(q, POSE_QD), h, rtol=0, atol=1e-6)
