"""The compiled plant's sincos (pumactl/plant/trig.py) against libm, within its stated bound."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.plant import trig


def angles() -> np.ndarray:
    rng = np.random.default_rng(1)
    near = (np.arange(-200, 200)[:, None] * np.pi / 2
            + rng.normal(0.0, 1e-9, (400, 25))).ravel()  # the reduction's worst cases
    return np.concatenate([rng.uniform(-20, 20, 20_000), rng.uniform(-1e5, 1e5, 5_000),
                           near, rng.uniform(-1e-8, 1e-8, 1_000), [0.0, -0.0, np.pi / 4]])


@pytest.mark.parametrize("compiled", [False, True])
def test_sincos_is_within_one_ulp_of_libm(compiled):
    fn = trig.sincos if compiled else trig._sincos
    if compiled and fn is trig._sincos:
        pytest.skip("numba not installed")
    xs = angles()
    got = np.array([fn(float(x)) for x in xs])
    for k, ref in ((0, np.sin(xs)), (1, np.cos(xs))):
        ulps = np.abs(got[:, k] - ref) / np.spacing(np.abs(ref))
        assert ulps.max() <= 1.0, (k, xs[np.argmax(ulps)])
        assert (ulps == 0).mean() > 0.9


def test_outside_the_reduced_range_and_for_nan_it_is_libm():
    for x in (1e5 * 1.0000001, -3e7, 1e300):
        assert trig.sincos(x) == (np.sin(x), np.cos(x))
    s, c = trig.sincos(float("nan"))
    assert np.isnan(s) and np.isnan(c)
