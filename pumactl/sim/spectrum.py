"""The HF torque metric's windowed power above its cutoff, fast for the window lengths
it meets.

The metric's window is the torque for ``t >= transient``: 9,001 samples for the
default 10 s run with a 1 s transient at 1 kHz, and 1000 k + 1 samples in general,
often a prime. numpy's FFT takes a prime length by Bluestein's algorithm, two complex
FFTs of a padded length over twice as long: 9,001 samples cost 9x what 9,000 do,
and the spectrum of a sweep's runs took a quarter of its workers' time.

For a prime length p whose p - 1 factors into small primes, Rader's algorithm turns
the DFT into a cyclic convolution of length p - 1: one real FFT of the reordered
input, its products with two precomputed spectra, two inverse real FFTs, all of the
smooth length p - 1, with the passes around them compiled. Any other length, or no
numba, goes to numpy's FFT. Both are the exact DFT up to rounding; the rounding
differs (within 1e-14 of the total power in every bin, ``tests/test_spectrum.py``), and
each row is transformed on its own, so a run's bits never depend on the rows beside it.
"""

from __future__ import annotations

import threading
from functools import lru_cache

import numpy as np

from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

# numpy's FFT is fast on lengths whose prime factors are all this small
_SMOOTH = 31
# below this, a prime length costs too little to be worth the reordering
_RADER_MIN = 256


def _prime_factors(n: int) -> list[int]:
    out, f = [], 2
    while f * f <= n:
        while n % f == 0:
            out.append(f)
            n //= f
        f += 1
    if n > 1:
        out.append(n)
    return out


@lru_cache(maxsize=64)
def uses_rader(m: int) -> bool:
    """Whether a window of m samples takes Rader's algorithm (a prime, m - 1 smooth)."""
    if m < _RADER_MIN:
        return False
    factors = _prime_factors(m)
    return len(factors) == 1 and max(_prime_factors(m - 1)) <= _SMOOTH


@lru_cache(maxsize=8)
def _rader_plan(p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For prime p: the input order g^j mod p (j = 0..p-2), the convolution index q of
    each output bin k = 1..(p-1)/2 (k = g^-q mod p), and the rFFTs of the real and the
    imaginary part of the kernel b_q = exp(-2 pi i g^-q / p), g a primitive root."""
    n = p - 1
    distinct = set(_prime_factors(n))
    g = next(c for c in range(2, p) if all(pow(c, n // f, p) != 1 for f in distinct))
    powers = np.empty(n, dtype=np.int64)  # g^j mod p
    value = 1
    for j in range(n):
        powers[j] = value
        value = value * g % p
    inverse = np.empty(n, dtype=np.int64)  # g^-q mod p = g^(n - q)
    inverse[0] = 1
    inverse[1:] = powers[:0:-1]
    q_of_bin = np.empty(p, dtype=np.int64)
    q_of_bin[inverse] = np.arange(n)
    angle = -2.0 * np.pi * inverse / p
    return (powers, q_of_bin[1:(p - 1) // 2 + 1], np.fft.rfft(np.cos(angle)),
            np.fft.rfft(np.sin(angle)))


def windowed_power_above(rows: np.ndarray, hann: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """sum_k keep[k] |rFFT((row - mean(row)) hann)_k|^2 of each row (R, m) -> (R,).

    By Rader's algorithm where the length :func:`uses_rader` (and numba is there): the
    mean, the window and the reordering in one compiled pass over each row, the power
    summed straight from the convolution, a third faster than numpy's steps around the
    same FFTs. Else numpy's FFT, step by step.
    """
    count, m = rows.shape
    if numba is None or not uses_rader(m):
        x = (rows - rows.mean(axis=-1, keepdims=True)) * hann
        return np.sum(keep * np.abs(np.fft.rfft(x, axis=-1)) ** 2, axis=-1)
    rows = np.ascontiguousarray(rows, dtype=float)
    order, q_of_bin, kernel_re, kernel_im = _rader_plan(m)
    reordered, spectrum, product, real, imag = _buffers(count, m)
    first = np.empty(count)
    total = np.empty(count)
    _rader_input(rows, hann, order, reordered, first, total)
    np.fft.rfft(reordered, axis=-1, out=spectrum)
    np.fft.irfft(np.multiply(spectrum, kernel_re, out=product), m - 1, axis=-1, out=real)
    np.fft.irfft(np.multiply(spectrum, kernel_im, out=product), m - 1, axis=-1, out=imag)
    out = np.empty(count)
    _power_from_convolution(real, imag, q_of_bin, keep, first, total, out)
    return out


_local = threading.local()


def _buffers(count: int, m: int) -> tuple[np.ndarray, ...]:
    """This thread's work arrays for ``count`` rows of length m, kept between calls: a
    fresh array of a few hundred KiB costs more in page faults than its FFT (an rFFT of
    3 x 9,000 samples: 0.13 ms into a kept array, 0.45 to 0.55 ms into a new one)."""
    cache = getattr(_local, "buffers", None)
    if cache is None or cache[0] != (count, m):
        n = m - 1
        half = n // 2 + 1
        cache = ((count, m), (np.empty((count, n)), np.empty((count, half), complex),
                              np.empty((count, half), complex), np.empty((count, n)),
                              np.empty((count, n))))
        _local.buffers = cache
    return cache[1]


if numba is not None:

    @njit(cache=True, error_model="numpy")
    def _rader_input(rows, hann, order, reordered, first, total):
        """Each row less its mean, times the window: reordered for Rader (g^j), and its
        first sample and its sum (the DC bin)."""
        count, m = rows.shape
        for r in range(count):
            mean = 0.0
            for n in range(m):
                mean += rows[r, n]
            mean /= m
            dc = 0.0
            for n in range(m):
                dc += (rows[r, n] - mean) * hann[n]
            total[r] = dc
            first[r] = (rows[r, 0] - mean) * hann[0]
            for j in range(m - 1):
                k = order[j]
                reordered[r, j] = (rows[r, k] - mean) * hann[k]

    @njit(cache=True, error_model="numpy")
    def _power_from_convolution(real, imag, q_of_bin, keep, first, total, out):
        """out[r] = sum_k keep[k] |X_k|^2, with X_0 the row's sum and X_k = x_0 + the
        convolution at q_of_bin[k - 1] for k = 1..(m-1)/2."""
        for r in range(real.shape[0]):
            power = keep[0] * total[r] * total[r]
            for k in range(1, q_of_bin.shape[0] + 1):
                q = q_of_bin[k - 1]
                re = first[r] + real[r, q]
                im = imag[r, q]
                power += keep[k] * (re * re + im * im)
            out[r] = power
