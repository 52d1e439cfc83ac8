"""The HF torque metric's power spectrum: Rader's algorithm for prime window lengths."""

import numpy as np
import pytest

from pumactl.sim import spectrum


def _torque_like(rng, rows, m):
    """A gravity hold, a slow transient, chattering and noise: a low-frequency part far
    above the high-frequency one, as the metric meets it."""
    t = np.arange(m) * 1e-3
    return (40.0 + 30.0 * np.exp(-t)[None] * rng.uniform(0.5, 1.5, (rows, 1))
            + 0.3 * np.sin(2 * np.pi * 180.0 * t)[None] + rng.normal(0, 0.05, (rows, m)))


def _windowed(x):
    m = x.shape[-1]
    return (x - x.mean(axis=-1, keepdims=True)) * np.hanning(m)


@pytest.mark.parametrize("m", [9001, 4001, 1009, 257])
def test_a_prime_length_takes_rader_and_every_bin_is_the_dft(m):
    """Each bin alone (a weight of one on it), and the whole spectrum, against numpy's.
    The rows are multiples of 2^-20 summing to exactly 0, so that both means are 0 in
    any order of summation and the two sides window the same numbers: only the FFTs
    differ."""
    assert spectrum.uses_rader(m)
    rng = np.random.default_rng(m)
    steps = np.round(_torque_like(rng, 3, m) * 2.0**20)
    steps -= np.round(steps.mean(axis=-1, keepdims=True))
    steps[:, -1] -= steps.sum(axis=-1)  # less than m steps: the signal stays itself
    x = steps * 2.0**-20
    assert (x.mean(axis=-1) == 0.0).all()
    hann = np.hanning(m)
    exact = np.abs(np.fft.rfft(_windowed(x), axis=-1)) ** 2
    total = exact.sum(axis=-1)
    one_hot = np.zeros(m // 2 + 1)
    got = np.empty_like(exact)
    for k in range(m // 2 + 1):
        one_hot[k] = 1.0
        got[:, k] = spectrum.windowed_power_above(x, hann, one_hot)
        one_hot[k] = 0.0
    assert np.max(np.abs(got - exact) / total[:, None]) < 1e-14
    # the high bins, 1e-6 of the total and less, to 1e-9 of themselves
    high = np.zeros(m // 2 + 1)
    high[m // 10:] = 1.0
    np.testing.assert_allclose(spectrum.windowed_power_above(x, hann, high),
                               exact[:, m // 10:].sum(-1), rtol=1e-9)


@pytest.mark.parametrize("m", [9000, 1001, 2, 3, 17, 101])
def test_other_lengths_are_numpys_spectrum_bit_for_bit(m):
    assert not spectrum.uses_rader(m)
    rng = np.random.default_rng(m)
    x = rng.normal(size=(4, m))
    keep = rng.uniform(0, 2, m // 2 + 1)
    exact = np.sum(keep * np.abs(np.fft.rfft(_windowed(x), axis=-1)) ** 2, axis=-1)
    np.testing.assert_array_equal(spectrum.windowed_power_above(x, np.hanning(m), keep),
                                  exact)


def test_a_rows_spectrum_does_not_depend_on_the_rows_beside_it():
    rng = np.random.default_rng(3)
    x = _torque_like(rng, 7, 9001)
    hann, keep = np.hanning(9001), rng.uniform(0, 2, 4501)
    together = spectrum.windowed_power_above(x, hann, keep)
    for i in range(7):
        np.testing.assert_array_equal(spectrum.windowed_power_above(x[i:i + 1], hann, keep)[0],
                                      together[i])


def _hf_by_numpy(window, dt, cutoff):
    """The HF torque RMS spelled out with numpy's FFT: the definition."""
    m = window.shape[-1]
    hann = np.hanning(m)
    x = (window - window.mean(axis=-1, keepdims=True)) * hann
    f = np.fft.rfftfreq(m, dt)
    weight = np.full(len(f), 2.0)
    weight[0] = 1.0
    if m % 2 == 0:
        weight[-1] = 1.0
    power = np.sum((f > cutoff) * weight * np.abs(np.fft.rfft(x, axis=-1)) ** 2, axis=-1)
    return np.sqrt(power / (m * np.sum(hann**2)))


@pytest.mark.parametrize("m", [9001, 4001, 1009, 9000, 1001])
def test_the_hf_metric_is_its_numpy_definition_and_a_runs_own(m):
    from pumactl.sim.measure import hf_torque_rms

    rng = np.random.default_rng(m)
    window = _torque_like(rng, 12, m).reshape(4, 3, m)
    got = hf_torque_rms(window, 1e-3, 50.0)
    np.testing.assert_allclose(got, _hf_by_numpy(window, 1e-3, 50.0), rtol=1e-13)
    for i in range(4):  # a run alone: the same bits
        np.testing.assert_array_equal(hf_torque_rms(window[i:i + 1], 1e-3, 50.0)[0], got[i])
