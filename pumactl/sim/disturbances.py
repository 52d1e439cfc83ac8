"""External disturbances, precomputed before the simulation loop.

Band-limited white noise follows Simulink's block of that name
(``shared/reference/noise-metrics-peers.md``): a Gaussian sample is drawn every
``Ts`` and held until the next one, so the correlation time is ``Ts`` and the
spectrum is the sinc^2 of a zero-order hold. With noise power ``P`` (the PSD
height) the samples have variance ``P / Ts``.

"40 % relative to the input signal amplitude" (the paper) is read through
``reading`` (r = relative_amplitude, A = amplitude):

- ``sigma`` (default): standard deviation ``r A``, i.e. ``P = (r A)^2 Ts``;
- ``peak``: a 3-sigma peak of ``r A``, i.e. standard deviation ``r A / 3``;
- ``power``: ``P = r A^2``, i.e. standard deviation ``A sqrt(r / Ts)``.

The default A for torque injection is 37.2 N m, |g1|: the scale of the gravity
torque on joint 2, the largest static load of the arm. 0.4 of the step read as
a torque (0.4 N m) would not show at all; see the reference notes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pumactl.sim.seeds import STREAM_NOISE, rng
from pumactl.spec import BandLimitedNoiseSpec, DisturbanceSpec, NoDisturbance

# |g1| of Table 2 (N m): the gravity-torque scale used as A for torque noise.
TORQUE_AMPLITUDE_DEFAULT = 37.2


@dataclass(frozen=True)
class Disturbance:
    """A held disturbance signal for a batch of N runs.

    Attributes
    ----------
    inject : {"none", "torque", "position"}
        Added to the applied joint torque (N m) or to the measured position (rad).
    levels : ndarray, shape (L, N, 3)
        The held values; level ``index[k]`` applies over controller period k.
    index : ndarray of int, shape (T,)
        Level index for every control period.
    sigma : ndarray, shape (N, 3)
        Standard deviation per run and joint (N m or rad); zero where disabled.
    """

    inject: str
    levels: np.ndarray
    index: np.ndarray
    sigma: np.ndarray

    def at_samples(self) -> np.ndarray:
        """The disturbance at every control period, shape (T, N, 3)."""
        return self.levels[self.index]


def noise_sigma(spec: BandLimitedNoiseSpec, default_amplitude: np.ndarray) -> np.ndarray:
    """Per-joint standard deviation of the held samples, shape (3,)."""
    enabled = np.asarray(spec.joints, dtype=float)
    if spec.power is not None:
        return enabled * np.sqrt(np.asarray(spec.power) / spec.sample_time)
    A = default_amplitude if spec.amplitude is None else np.asarray(spec.amplitude)
    r = spec.relative_amplitude
    if spec.reading == "sigma":
        sigma = r * A
    elif spec.reading == "peak":
        sigma = r * A / 3.0
    else:
        sigma = A * np.sqrt(r / spec.sample_time)
    return enabled * sigma


def make(
    specs: Sequence[DisturbanceSpec],
    t: np.ndarray,
    seeds: Sequence[int],
    reference_excursion: np.ndarray,
) -> Disturbance:
    """Precompute the disturbance for a batch of N runs.

    Parameters
    ----------
    specs : sequence of DisturbanceSpec, length N
        One per run, all of one type, injection point and sample time.
    t : ndarray, shape (T,)
        Controller sample times (s), starting at 0.
    seeds : sequence of int, length N
        Root seed of each run; run i draws from its own stream, so a run in a
        batch sees the same noise as when it runs alone.
    reference_excursion : ndarray, shape (N, 3)
        Peak-to-peak range of each run's q_d, the default A for position
        injection (rad).
    """
    n = len(seeds)
    joints = np.shape(reference_excursion)[-1]  # 3 for the paper's arm
    first = specs[0]
    if isinstance(first, NoDisturbance):
        return Disturbance("none", np.zeros((1, n, joints)), np.zeros(len(t), dtype=np.intp),
                           np.zeros((n, joints)))
    sigma = np.empty((n, joints))
    for i, spec in enumerate(specs):
        default_amplitude = (np.full(joints, TORQUE_AMPLITUDE_DEFAULT)
                             if spec.inject == "torque"
                             else np.asarray(reference_excursion[i], dtype=float))
        sigma[i] = noise_sigma(spec, default_amplitude)
    # Round before flooring so that t = k * Ts lands on level k despite float error.
    index = np.floor(np.round(t / first.sample_time, 9)).astype(np.intp)
    n_levels = int(index[-1]) + 1
    levels = np.empty((n_levels, n, joints))
    for i, (spec, seed) in enumerate(zip(specs, seeds, strict=True)):
        noise_seed = seed if spec.seed is None else spec.seed
        levels[:, i, :] = rng(noise_seed, STREAM_NOISE).standard_normal((n_levels, joints))
    return Disturbance(first.inject, levels * sigma, index, sigma)
