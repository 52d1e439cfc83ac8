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


@pytest.mark.parametrize("m", [9001, 4001, 1009, 257])
def test_a_prime_length_takes_rader_and_is_the_dft(m):
    assert spectrum.uses_rader(m)
    rng = np.random.default_rng(m)
    x = _torque_like(rng, 3, m)
    x -= x.mean(axis=-1, keepdims=True)
    x *= np.hanning(m)
    exact = np.abs(np.fft.rfft(x, axis=-1)) ** 2
    got = spectrum.rfft_power(x)
    assert got.shape == exact.shape
    total = exact.sum(axis=-1, keepdims=True)
    assert np.max(np.abs(got - exact) / total) < 1e-14
    # the high bins, 1e-6 of the total and less, to 1e-9 of themselves
    high = slice(m // 10, None)
    np.testing.assert_allclose(got[:, high].sum(-1), exact[:, high].sum(-1), rtol=1e-9)


@pytest.mark.parametrize("m", [9000, 1001, 2, 3, 17, 101])
def test_other_lengths_are_numpys_spectrum_bit_for_bit(m):
    assert not spectrum.uses_rader(m)
    x = np.random.default_rng(m).normal(size=(4, m))
    np.testing.assert_array_equal(spectrum.rfft_power(x), np.abs(np.fft.rfft(x, axis=-1)) ** 2)


def test_a_rows_spectrum_does_not_depend_on_the_rows_beside_it():
    rng = np.random.default_rng(3)
    x = _torque_like(rng, 7, 9001)
    together = spectrum.rfft_power(x)
    for i in range(7):
        np.testing.assert_array_equal(spectrum.rfft_power(x[i:i + 1])[0], together[i])
        np.testing.assert_array_equal(spectrum.rfft_power(x[i]), together[i])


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
