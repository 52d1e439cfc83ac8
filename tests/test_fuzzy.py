"""Type-1 fuzzy systems: memberships, firing strengths, approximation."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.control.fuzzy import Partition, active_pair, evaluate, firing_strengths


@pytest.mark.parametrize("shape", ["triangular", "gaussian"])
def test_firing_strengths_sum_to_one_over_and_beyond_the_universe(shape):
    parts = (Partition(-2.0, 2.0, 5, shape), Partition(-10.0, 10.0, 7, shape))
    x1, x2 = np.meshgrid(np.linspace(-3, 3, 61), np.linspace(-15, 15, 61))
    eps = firing_strengths(parts, x1, x2)
    assert eps.shape == x1.shape + (35,)
    np.testing.assert_allclose(eps.sum(axis=-1), 1.0, rtol=0, atol=1e-14)
    assert eps.min() >= 0.0


def test_triangular_memberships_known_values():
    p = Partition(-2.0, 2.0, 5)  # centres -2, -1, 0, 1, 2
    np.testing.assert_allclose(p.memberships(0.5), [0, 0, 0.5, 0.5, 0])
    np.testing.assert_allclose(p.memberships(-2.0), [1, 0, 0, 0, 0])
    np.testing.assert_allclose(p.memberships(7.0), [0, 0, 0, 0, 1])  # clipped: a shoulder
    np.testing.assert_allclose(p.memberships(-0.25), [0, 0.25, 0.75, 0, 0])
    # a partition of unity with at most two active sets, which active_pair names
    x = np.linspace(-3, 3, 1001)
    m = p.memberships(x)
    assert np.all((m > 0).sum(axis=-1) <= 2)
    i0, t = active_pair(p, x)
    rows = np.arange(len(x))
    np.testing.assert_allclose(m[rows, i0], 1 - t, atol=1e-15)
    np.testing.assert_allclose(m[rows, i0 + 1], t, atol=1e-15)


def test_gaussian_memberships_known_values():
    p = Partition(0.0, 4.0, 5, "gaussian")  # spacing 1, sigma 0.5
    m = p.memberships(2.0)
    np.testing.assert_allclose(m[2], 1.0)
    np.testing.assert_allclose(m[[1, 3]], np.exp(-2.0))  # one spacing = 2 sigma
    np.testing.assert_allclose(m[[0, 4]], np.exp(-8.0))


def test_partition_rejects_bad_universes():
    with pytest.raises(ValueError, match="high > low"):
        Partition(1.0, 1.0, 3)
    with pytest.raises(ValueError, match="at least 2"):
        Partition(0.0, 1.0, 1)


def fit_error(n: int) -> float:
    """Least-squares consequents for sin(x1) cos(x2) on [-pi, pi]^2; max error off-grid."""
    parts = (Partition(-np.pi, np.pi, n), Partition(-np.pi, np.pi, n))
    rng = np.random.default_rng(1)
    x1, x2 = rng.uniform(-np.pi, np.pi, (2, 4000))
    target = np.sin(x1) * np.cos(x2)
    eps = firing_strengths(parts, x1, x2)
    theta, *_ = np.linalg.lstsq(eps, target, rcond=None)
    y1, y2 = rng.uniform(-np.pi, np.pi, (2, 4000))
    return float(np.abs(evaluate(theta, firing_strengths(parts, y1, y2))
                        - np.sin(y1) * np.cos(y2)).max())


def test_a_fuzzy_system_approximates_a_smooth_function():
    coarse, fine = fit_error(9), fit_error(17)
    assert fine < 0.05                 # universal approximation, in practice
    assert fine < 0.5 * coarse         # and it improves with more sets (about h^2)
