"""Tracking, effort and chattering metrics from a :class:`~pumactl.sim.SimResult`.

The definitions live in :data:`pumactl.spec.metrics.DEFINITIONS` and nowhere
else; the docs and ``metrics.json`` quote them. :func:`compute` gives them from
the streaming accumulators of :mod:`pumactl.sim.measure`: those the compiled
loop filled while it ran, or, for a loop that recorded its series instead, a
compiled pass over the records that folds the same samples the same way (so a
run's metrics are the same bits whatever engine or batch ran it).
:func:`compute_reference` is the numpy statement of every definition over the
whole series; tests hold the streaming metrics to it.
``e = q - q_d`` uses the true joint position.
Integrals are left Riemann sums over the control periods (the torque is held
over each period, so for torque terms the sum is exact). Samples after a
divergence are NaN, so the metrics of a diverged run are NaN where they need them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pumactl.plant.compiled import available as compiled_available
from pumactl.sim import SimResult
from pumactl.sim import measure as streaming
from pumactl.spec import MetricsSpec
from pumactl.spec.metrics import DEFINITIONS as DEFINITIONS  # the catalogue, re-exported
from pumactl.spec.metrics import OVERALL as OVERALL

# Step metrics are NaN for joints that do not move (final = start) and for a sine.
STEP_METRICS = streaming.STEP_METRICS


@dataclass(frozen=True)
class Metrics:
    """Metrics for a batch of N runs.

    Attributes
    ----------
    status : (N,) "ok" or "diverged"
    rms_error : (N,) overall RMS error (rad)
    joints : dict name -> ndarray (N, 3), per :data:`DEFINITIONS`
    """

    status: np.ndarray
    rms_error: np.ndarray
    joints: dict[str, np.ndarray]

    def for_run(self, i: int = 0) -> dict:
        """JSON-ready metrics of run ``i``; NaN becomes ``None`` (null)."""
        return {
            "status": str(self.status[i]),
            "rms_error": _plain(self.rms_error[i]),
            # one conversion of the row to Python floats, then a test per value (numpy's
            # isfinite per element was half of a sweep worker's own time per run)
            "joints": {name: [x if math.isfinite(x) else None
                              for x in np.asarray(values[i], dtype=float).tolist()]
                       for name, values in self.joints.items()},
        }


def flatten(record: dict) -> dict[str, float | None]:
    """A run record's metrics (``Metrics.for_run``'s form) as flat columns: ``rms_error``,
    then ``<metric>_<joint>``; null where undefined."""
    m = record["metrics"]
    flat = {"rms_error": m["rms_error"]}
    for name, values in m["joints"].items():
        for j, v in enumerate(values, start=1):
            flat[f"{name}_{j}"] = v
    return flat


def _plain(x: float) -> float | None:
    return None if not np.isfinite(x) else float(x)


def compute(result: SimResult, spec: MetricsSpec,
            step: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> Metrics:
    """All metrics of a result, streamed (see the module's docstring).

    Parameters as :func:`compute_reference`. Without numba, the reference computes them.
    """
    if result.measured is None and not compiled_available():
        return compute_reference(result, spec, step)
    mp = streaming.metric_setup(result.t, spec, step, result.batch_size, result.q.shape[-1]
                                if result.q is not None else result.measured[0].shape[1])
    if result.measured is not None:
        acc, hf = result.measured
    else:
        acc = streaming.accumulate_records(result.q, result.q_d, result.tau, result.s, mp)
        hf = streaming.hf_torque_rms(_rows(result.tau[mp.k_after:]),
                                     result.t[1] - result.t[0], spec.cutoff)
    overall, joints = streaming.finish(acc, hf, mp)
    return Metrics(result.status, overall, joints)


def compute_reference(result: SimResult, spec: MetricsSpec,
                      step: tuple[np.ndarray, np.ndarray, np.ndarray] | None) -> Metrics:
    """All metrics of a recorded result, in numpy over the whole series (the reference).

    Parameters
    ----------
    result : SimResult
    spec : MetricsSpec
        Transient, cutoff frequency and settling band.
    step : (start, final, t0) or None
        The point-to-point move of each run, for overshoot, rise and settling
        time: start and final (N, 3) or (3,) rad, t0 (N,) or scalar s.
        ``None`` (a sine) leaves them NaN.
    """
    t = result.t
    dt = t[1] - t[0]
    duration = t[-1] - t[0]
    q = result.q
    q_d = np.broadcast_to(result.q_d if result.q_d.ndim == 3 else result.q_d[:, None, :],
                          q.shape)
    # Reductions run over each run's own contiguous time row, (N, 3, T): numpy then
    # sums every row the same way whatever the batch size, the member's place in it,
    # or the memory layout an engine recorded in, so a run's metrics are the same
    # bits alone and in any batch (and a resumed sweep is byte-identical).
    e = _rows(q - q_d)
    tau = _rows(result.tau)
    tail = t >= t[0] + 0.9 * duration
    after = t >= t[0] + spec.transient
    with np.errstate(invalid="ignore"):
        joints = {
            "ss_error": e[..., tail].mean(axis=-1),
            "ss_error_final": e[..., -1].copy(),
            "rms_error": np.sqrt(np.mean(e**2, axis=-1)),
            "ss_rms_error": np.sqrt(np.mean(e[..., tail] ** 2, axis=-1)),
            "iae": np.sum(np.abs(e), axis=-1) * dt,
            "ise": np.sum(e**2, axis=-1) * dt,
            "itae": np.sum(t * np.abs(e), axis=-1) * dt,
            **_step_metrics(t, q, step, spec.settling_band),
            "control_effort": np.sum(tau[..., :-1] ** 2, axis=-1) * dt,
            "peak_torque": np.max(np.abs(tau[..., :-1]), axis=-1),
            "tv_rate": _tv_rate(t[after], tau[..., after]),
            "hf_torque_rms": streaming.hf_torque_rms(tau[..., after], dt, spec.cutoff),
            "s_sign_change_rate": _sign_change_rate(t[after], result.s[after], spec.s_deadband),
        }
        n = e.shape[0]
        overall = np.sqrt(np.mean(e.reshape(n, -1) ** 2, axis=-1))
    return Metrics(result.status, overall, joints)


def _rows(x: np.ndarray) -> np.ndarray:
    """(T, N, 3) -> (N, 3, T), C-contiguous: each run's and joint's series as one row."""
    return np.ascontiguousarray(np.moveaxis(x, 0, -1))


def _step_metrics(t, q, step, band) -> dict[str, np.ndarray]:
    n = q.shape[1]
    out = {name: np.full((n, q.shape[2]), np.nan) for name in STEP_METRICS}
    if step is None:
        return out
    start, final, t0 = (np.asarray(x, dtype=float) for x in step)
    t0 = t0.reshape(-1, 1) if t0.ndim else t0  # (N, 1): broadcasts over joints
    delta = final - start
    moving = np.abs(delta) > 0
    if not moving.any():
        return out
    # Progress along the move, 0 at start and 1 at final, per sample, run, joint.
    with np.errstate(divide="ignore", invalid="ignore"):
        progress = (q - start) / np.where(moving, delta, 1.0)
    valid = np.all(np.isfinite(q), axis=(0, 2))  # (N,) runs with a full record
    out["overshoot"] = np.where(moving, np.clip(np.max(progress, axis=0) - 1, 0, None) * 100,
                                np.nan)
    t10 = _first_time(t, progress >= 0.1)
    t90 = _first_time(t, progress >= 0.9)
    out["rise_time"] = np.where(moving, t90 - t10, np.nan)
    outside = np.abs(progress - 1.0) > band
    last_out = _last_index(outside)  # -1 if always inside
    settle = np.where(last_out + 1 < len(t), t[np.minimum(last_out + 1, len(t) - 1)] - t0,
                      np.nan)
    settle = np.where(last_out < 0, 0.0, settle)
    out["settling_time"] = np.where(moving, np.clip(settle, 0, None), np.nan)
    for name in STEP_METRICS:
        out[name][~valid] = np.nan
    return out


def _first_time(t: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Time of the first True along axis 0, NaN if never; (T, N, 3) -> (N, 3)."""
    hit = mask.any(axis=0)
    return np.where(hit, t[np.argmax(mask, axis=0)], np.nan)


def _last_index(mask: np.ndarray) -> np.ndarray:
    """Index of the last True along axis 0, -1 if none; (T, N, 3) -> (N, 3)."""
    T = mask.shape[0]
    rev = np.argmax(mask[::-1], axis=0)
    return np.where(mask.any(axis=0), T - 1 - rev, -1)


def _tv_rate(t: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Total variation per second of rows tau (N, 3, T)."""
    span = t[-1] - t[0] if len(t) > 1 else np.nan
    return np.sum(np.abs(np.diff(tau, axis=-1)), axis=-1) / span


def _sign_change_rate(t: np.ndarray, s: np.ndarray, deadband: float) -> np.ndarray:
    span = t[-1] - t[0] if len(t) > 1 else np.nan
    # Rounding noise on a converged s (|s| ~ 1e-13) is not chattering.
    sign = np.where(np.abs(s) > deadband, np.sign(s), 0.0)
    # Carry the last nonzero sign forward over exact zeros, so that touching 0
    # is not a change and leaving it on the same side is not one either.
    steps = np.arange(len(sign)).reshape((-1,) + (1,) * (sign.ndim - 1))
    last_nonzero = np.maximum.accumulate(np.where(sign != 0, steps, 0), axis=0)
    filled = np.take_along_axis(sign, last_nonzero, axis=0)
    flips = (filled[1:] != filled[:-1]) & (filled[1:] != 0) & (filled[:-1] != 0)
    return flips.sum(axis=0) / span
