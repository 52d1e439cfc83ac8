"""Band-limited white noise, as Simulink defines it."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.sim import disturbances
from pumactl.sim.loop import sample_times
from pumactl.spec import from_dict


def noise(spec: dict, duration: float = 100.0, seeds=(0,), rate: float = 1000.0):
    scenario = from_dict({"disturbance": {"type": "band_limited_noise", **spec},
                                 "sim": {"duration": duration, "max_memory_mb": 1e5},
                                 "controller": {"rate": rate}})
    t = sample_times(duration, rate)
    n = len(seeds)
    return t, disturbances.make([scenario.disturbance] * n, t, list(seeds),
                                np.tile([1.0, 2.0, 0.0], (n, 1)))


def test_samples_are_held_for_the_sample_time():
    t, d = noise({"sample_time": 0.1}, duration=2.0)
    x = d.at_samples()[:, 0, :]
    # 100 controller samples per level: constant inside, changing between levels
    levels = x.reshape(-1, 1, 3)[:-1].reshape(20, 100, 3)
    np.testing.assert_array_equal(levels, levels[:, :1, :].repeat(100, axis=1))
    assert np.all(np.diff(levels[:, 0, :], axis=0) != 0)


@pytest.mark.parametrize(("reading", "expected"), [
    ("sigma", 0.4 * 37.2),
    ("peak", 0.4 * 37.2 / 3),
    ("power", 37.2 * np.sqrt(0.4 / 0.1)),
])
def test_readings_of_relative_amplitude(reading, expected):
    _, d = noise({"reading": reading, "sample_time": 0.1}, duration=1000.0, rate=10.0)
    np.testing.assert_allclose(d.sigma[0], expected)
    sd = d.levels[:, 0, :].std(axis=0)  # 10,000 levels
    np.testing.assert_allclose(sd, expected, rtol=0.03)


def test_power_sets_variance_p_over_ts():
    _, d = noise({"power": [0.5, 2.0, 0.0], "sample_time": 0.01}, duration=100.0, rate=100.0)
    np.testing.assert_allclose(d.sigma[0], np.sqrt(np.array([0.5, 2.0, 0.0]) / 0.01))


def test_joint_enable_and_position_default_amplitude():
    _, d = noise({"joints": [True, False, True], "inject": "position"}, duration=1.0)
    # A for position injection is the reference excursion (here 1, 2, 0 rad)
    np.testing.assert_allclose(d.sigma[0], [0.4, 0.0, 0.0])
    assert d.inject == "position"
    assert np.all(d.levels[:, :, 1] == 0)


def test_seeded_and_independent_per_run():
    _, a = noise({}, duration=5.0, seeds=(1, 2))
    _, b = noise({}, duration=5.0, seeds=(2,))
    np.testing.assert_array_equal(a.levels[:, 1], b.levels[:, 0])  # same seed, same noise
    assert not np.array_equal(a.levels[:, 0], a.levels[:, 1])
    _, c = noise({"seed": 99}, duration=5.0, seeds=(1, 2))
    np.testing.assert_array_equal(c.levels[:, 0], c.levels[:, 1])  # a fixed noise seed


def test_no_disturbance_is_zero():
    s = from_dict({})
    t = sample_times(1.0, 1000.0)
    d = disturbances.make([s.disturbance], t, [0], np.ones((1, 3)))
    assert d.inject == "none" and not d.at_samples().any()
