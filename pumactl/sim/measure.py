"""Streaming metrics: every metric of ``docs/metrics.md``, accumulated sample by sample.

The compiled loop (:mod:`pumactl.sim.kernel`) calls :func:`accumulate` at every
sample of every run while it simulates, so a sweep that keeps no time series
never holds one. A loop that records its series (the Python loop, the integer
model) gets the same numbers from :func:`accumulate_records`, a compiled pass
over the records that calls the same function in the same order: a run's
metric bits depend on its samples only, not on the engine or the batch it
shared. :func:`finish` turns the accumulators into the metrics.

One metric needs more than running sums: the high-frequency torque RMS is a
Hann-windowed spectrum of the torque for ``t >= transient``. The loop keeps
exactly that window of the torque, for one block of runs at a time (the
kernel's block, bounded by ``sim.max_memory_mb``), and :func:`hf_torque_rms` takes its spectrum as
``pumactl.analysis.metrics`` always has (the same function, so the same bits).

The numpy definitions in :func:`pumactl.analysis.metrics.compute_reference` stay
the reference; tests hold these to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pumactl.plant.compiled import kernel_array, numba
from pumactl.sim import spectrum

if numba is not None:
    from numba import njit

# Accumulator slots per run and joint, (N, 3, SLOTS)
(SUM_E_TAIL, E_FINAL, SUM_E2, SUM_E2_TAIL, SUM_ABS_E, SUM_T_ABS_E, MAX_PROGRESS, K10, K90,
 K_OUTSIDE, SUM_TAU2, TV, TAU_PREV, FLIPS, LAST_SIGN, PEAK_TAU) = range(16)
SLOTS = 16
# Runs per spectrum call of the HF torque RMS: one, because on these machines a
# fresh temporary of a few MiB costs more in page faults than its FFT (one run's window
# is 3 joints x 9,001 samples for a 10 s run, 0.2 MiB; eight at once took twice as
# long per run, benchmarks/README.md).
HF_SPECTRA = 1


@dataclass(frozen=True)
class MetricSetup:
    """What the accumulator needs besides the samples, for a batch of N runs.

    Attributes
    ----------
    t : (T,) s, the sample times
    k_tail, k_after : int
        First sample of the last 10 % of the horizon, and first with ``t >= transient``.
    start, denominator : (N, 3) rad
        The step's start and ``final - start`` (1 where the joint does not move): the
        progress along the move is ``(q - start) / denominator``.
    moving : (N, 3) bool, or None for a sine (no step metrics)
    t0 : (N,) s, the step's start time
    band, deadband, cutoff : the metric settings (fraction, rad/s, Hz)
    """

    t: np.ndarray
    k_tail: int
    k_after: int
    start: np.ndarray
    denominator: np.ndarray
    moving: np.ndarray | None
    t0: np.ndarray
    band: float
    deadband: float
    cutoff: float

    @property
    def has_step(self) -> bool:
        return self.moving is not None


def metric_setup(t: np.ndarray, spec, step, n: int, joints: int = 3) -> MetricSetup:
    """The :class:`MetricSetup` of a batch of ``n`` runs of ``joints`` joints sampled at
    ``t`` (a :class:`~pumactl.spec.MetricsSpec`; ``step`` = (start, final, t0) or None)."""
    duration = t[-1] - t[0]
    k_tail = int(np.argmax(t >= t[0] + 0.9 * duration))
    after = t >= t[0] + spec.transient
    k_after = int(np.argmax(after)) if after.any() else len(t)
    if step is None:
        zeros = np.zeros((n, joints))
        return MetricSetup(t, k_tail, k_after, zeros, np.ones((n, joints)), None, np.zeros(n),
                          spec.settling_band, spec.s_deadband, spec.cutoff)
    start, final, t0 = (np.asarray(x, dtype=float) for x in step)
    start = np.ascontiguousarray(np.broadcast_to(start, (n, joints)))
    delta = np.broadcast_to(final, (n, joints)) - start
    moving = np.abs(delta) > 0
    return MetricSetup(t, k_tail, k_after, start,
                      np.ascontiguousarray(np.where(moving, delta, 1.0)), moving,
                      np.ascontiguousarray(np.broadcast_to(t0, (n,))), spec.settling_band,
                      spec.s_deadband, spec.cutoff)


def start_accumulators(n: int, joints: int = 3) -> np.ndarray:
    """Fresh accumulators (N, joints, SLOTS): sums 0, maxima -inf, first/last indices -1."""
    acc = np.zeros((n, joints, SLOTS))
    acc[..., MAX_PROGRESS] = -np.inf
    acc[..., (K10, K90, K_OUTSIDE)] = -1.0
    return acc


if numba is not None:

    @njit(cache=True, error_model="numpy")
    def accumulate(acc, k, T, t_k, e, q, tau, s, k_tail, k_after, start, denominator,
                   has_step, band, deadband):
        """Fold sample ``k`` of one run into its accumulators ``acc`` (3, SLOTS).

        ``e``, ``q``, ``tau``, ``s`` are (3,) at this sample (NaN past a divergence,
        which makes the metrics that need those samples NaN, as in the reference);
        ``start``, ``denominator`` the run's (3,) step rows.
        """
        tail = k >= k_tail
        last = k == T - 1
        after = k >= k_after
        for j in range(e.shape[0]):  # the joints (3 for the paper's arm)
            ej = e[j]
            abs_e = abs(ej)
            e2 = ej * ej
            acc[j, SUM_E2] += e2
            acc[j, SUM_ABS_E] += abs_e
            acc[j, SUM_T_ABS_E] += t_k * abs_e
            if tail:
                acc[j, SUM_E_TAIL] += ej
                acc[j, SUM_E2_TAIL] += e2
            if last:
                acc[j, E_FINAL] = ej
            else:
                acc[j, SUM_TAU2] += tau[j] * tau[j]  # tau is held over [t_k, t_k+1)
                peak = abs(tau[j])
                if not peak <= acc[j, PEAK_TAU]:  # a NaN (past a divergence) sticks
                    acc[j, PEAK_TAU] = peak
            if has_step:
                p = (q[j] - start[j]) / denominator[j]
                if p > acc[j, MAX_PROGRESS]:
                    acc[j, MAX_PROGRESS] = p
                if acc[j, K10] < 0 and p >= 0.1:
                    acc[j, K10] = k
                if acc[j, K90] < 0 and p >= 0.9:
                    acc[j, K90] = k
                if abs(p - 1.0) > band:
                    acc[j, K_OUTSIDE] = k
            if after:
                if k > k_after:
                    acc[j, TV] += abs(tau[j] - acc[j, TAU_PREV])
                acc[j, TAU_PREV] = tau[j]
                sj = s[j]
                if abs(sj) > deadband:
                    sign = 1.0 if sj > 0 else -1.0
                    if acc[j, LAST_SIGN] != 0.0 and sign != acc[j, LAST_SIGN]:
                        acc[j, FLIPS] += 1.0
                    acc[j, LAST_SIGN] = sign

    @njit(cache=True, error_model="numpy")
    def accumulate_lanes(acc, k, T, t_k, e, q, tau, s, k_tail, k_after, start, denominator,
                         has_step, band, deadband):
        """:func:`accumulate` for W runs at once: ``acc`` (3, SLOTS, W), the samples and
        the step rows (3, W). Each lane takes :func:`accumulate`'s operations in its
        order (a branch on a sample becomes a select), so its sums are the same bits; the
        caller keeps a lane's accumulators only while the lane holds a live run."""
        W = e.shape[1]
        tail = k >= k_tail
        last = k == T - 1
        after = k >= k_after
        kf = float(k)
        for j in range(3):
            a = acc[j]
            for l in range(W):
                ej = e[j, l]
                abs_e = abs(ej)
                e2 = ej * ej
                a[SUM_E2, l] += e2
                a[SUM_ABS_E, l] += abs_e
                a[SUM_T_ABS_E, l] += t_k * abs_e
            if tail:
                for l in range(W):
                    ej = e[j, l]
                    a[SUM_E_TAIL, l] += ej
                    a[SUM_E2_TAIL, l] += ej * ej
            if last:
                for l in range(W):
                    a[E_FINAL, l] = e[j, l]
            else:
                for l in range(W):
                    tj = tau[j, l]
                    a[SUM_TAU2, l] += tj * tj
                    peak = abs(tj)
                    old = a[PEAK_TAU, l]
                    a[PEAK_TAU, l] = old if peak <= old else peak  # a NaN sticks
            if has_step:
                for l in range(W):
                    p = (q[j, l] - start[j, l]) / denominator[j, l]
                    old = a[MAX_PROGRESS, l]
                    a[MAX_PROGRESS, l] = p if p > old else old
                    k10 = a[K10, l]
                    a[K10, l] = kf if (k10 < 0 and p >= 0.1) else k10
                    k90 = a[K90, l]
                    a[K90, l] = kf if (k90 < 0 and p >= 0.9) else k90
                    ko = a[K_OUTSIDE, l]
                    a[K_OUTSIDE, l] = kf if abs(p - 1.0) > band else ko
            if after:
                if k > k_after:
                    for l in range(W):
                        a[TV, l] += abs(tau[j, l] - a[TAU_PREV, l])
                for l in range(W):
                    a[TAU_PREV, l] = tau[j, l]
                    sj = s[j, l]
                    sign = 1.0 if sj > 0 else -1.0
                    last_sign = a[LAST_SIGN, l]
                    counted = abs(sj) > deadband
                    flip = counted and last_sign != 0.0 and sign != last_sign
                    a[FLIPS, l] += 1.0 if flip else 0.0
                    a[LAST_SIGN, l] = sign if counted else last_sign

    @njit(cache=True, error_model="numpy")
    def accumulate_batch(acc, k, T, t_k, q, q_d, tau, s, k_tail, k_after, start,
                         denominator, has_step, band, deadband):
        """Fold sample ``k`` of every run of a batch into ``acc`` (N, joints, SLOTS):
        ``q``, ``tau``, ``s`` (N, joints) as the records would hold them (NaN past a
        divergence), ``q_d`` (1 or N, joints). :func:`accumulate` per run, as
        :func:`accumulate_records` calls it: the same bits as the records' pass."""
        n, joints = q.shape
        shared = q_d.shape[0] == 1
        e = np.empty(joints)
        for i in range(n):
            r = 0 if shared else i
            for j in range(joints):
                e[j] = q[i, j] - q_d[r, j]
            accumulate(acc[i], k, T, t_k, e, q[i], tau[i], s[i], k_tail, k_after, start[i],
                       denominator[i], has_step, band, deadband)

    @njit(cache=True, error_model="numpy")
    def _accumulate_records(t, q, q_d, tau, s, k_tail, k_after, start, denominator,
                            has_step, band, deadband, acc):
        T, n, joints = q.shape[0], q.shape[1], q.shape[2]
        shared = q_d.shape[1] == 1
        e = np.empty(joints)
        for i in range(n):
            r = 0 if shared else i
            for k in range(T):
                for j in range(joints):
                    e[j] = q[k, i, j] - q_d[k, r, j]
                accumulate(acc[i], k, T, t[k], e, q[k, i], tau[k, i], s[k, i], k_tail,
                           k_after, start[i], denominator[i], has_step, band, deadband)


def accumulate_records(q: np.ndarray, q_d: np.ndarray, tau: np.ndarray, s: np.ndarray,
                       mp: MetricSetup) -> np.ndarray:
    """The accumulators (N, 3, SLOTS) of recorded series (T, N, 3) (``q_d`` (T, 3) or
    (T, N, 3)): :func:`accumulate` over every sample, as the compiled loop does."""
    n = q.shape[1]
    acc = start_accumulators(n, q.shape[2])
    q_d = q_d[:, None, :] if q_d.ndim == 2 else q_d
    a = kernel_array  # one argument type, one compilation
    _accumulate_records(a(mp.t), a(q), a(q_d), a(tau), a(s), mp.k_tail, mp.k_after,
                        a(mp.start), a(mp.denominator), mp.has_step, mp.band, mp.deadband,
                        acc)
    return acc


@lru_cache(maxsize=8)
def _hann(m: int) -> tuple[np.ndarray, float]:
    """The Hann window of m samples (read-only) and its sum of squares: a sweep's runs
    share one window length, and the window cost a seventh of the metric's time."""
    hann = np.hanning(m)
    hann.flags.writeable = False
    return hann, float(np.sum(hann**2))


@lru_cache(maxsize=8)
def _kept_bins(m: int, dt: float, cutoff: float) -> np.ndarray:
    """Each rFFT bin's weight in the one-sided power above ``cutoff`` (read-only): every
    bin but DC (and Nyquist for even m) counts twice, and none at or below the cutoff."""
    f = np.fft.rfftfreq(m, dt)
    weight = np.full(len(f), 2.0)
    weight[0] = 1.0
    if m % 2 == 0:
        weight[-1] = 1.0
    keep = (f > cutoff) * weight
    keep.flags.writeable = False
    return keep


def hf_torque_rms(window: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """RMS of the content of rows ``window`` (N, 3, M) above ``cutoff`` Hz, by Parseval
    on the rFFT (each row on its own, so a run's bits do not depend on its batch)."""
    m = window.shape[-1]
    if m < 2:
        return np.full(window.shape[:-1], np.nan)
    # The Hann window keeps a strong low-frequency torque (the gravity hold, a
    # slow transient) from leaking into the bins above the cutoff.
    hann, hann_power = _hann(m)
    keep = _kept_bins(m, dt, cutoff)
    kept = spectrum.windowed_power_above(window.reshape(-1, m), hann, keep)
    kept = kept.reshape(window.shape[:-1])  # sum_k keep_k |X_k|^2 of every row
    # Parseval with the window's power: E[x^2] = sum |X_k|^2 / (m sum w^2)
    return np.sqrt(kept / (m * hann_power))


def finish(acc: np.ndarray, hf: np.ndarray, mp: MetricSetup) -> tuple[np.ndarray, dict]:
    """The metrics from accumulators (N, 3, SLOTS) and the HF torque RMS (N, 3):
    (overall RMS error (N,), per-joint metrics name -> (N, 3)), as
    :data:`pumactl.spec.metrics.DEFINITIONS` defines them."""
    t = mp.t
    T = len(t)
    dt = t[1] - t[0]
    n_tail = T - mp.k_tail
    after = t[mp.k_after:]
    span = after[-1] - after[0] if len(after) > 1 else np.nan
    with np.errstate(invalid="ignore"):
        joints = {
            "ss_error": acc[..., SUM_E_TAIL] / n_tail,
            "ss_error_final": acc[..., E_FINAL].copy(),
            "rms_error": np.sqrt(acc[..., SUM_E2] / T),
            "ss_rms_error": np.sqrt(acc[..., SUM_E2_TAIL] / n_tail),
            "iae": acc[..., SUM_ABS_E] * dt,
            "ise": acc[..., SUM_E2] * dt,
            "itae": acc[..., SUM_T_ABS_E] * dt,
            **_step_metrics(acc, mp),
            "control_effort": acc[..., SUM_TAU2] * dt,
            "peak_torque": acc[..., PEAK_TAU].copy(),
            "tv_rate": acc[..., TV] / span,
            "hf_torque_rms": hf,
            "s_sign_change_rate": acc[..., FLIPS] / span,
        }
        sums = acc[..., SUM_E2]
        total = sums[:, 0]
        for j in range(1, sums.shape[1]):  # left to right: the paper's arm's bits
            total = total + sums[:, j]
        overall = np.sqrt(total / (sums.shape[1] * T))
    return overall, joints


STEP_METRICS = ("overshoot", "rise_time", "settling_time")


def _step_metrics(acc: np.ndarray, mp: MetricSetup) -> dict[str, np.ndarray]:
    n = acc.shape[0]
    out = {name: np.full((n, acc.shape[1]), np.nan) for name in STEP_METRICS}
    if not mp.has_step or not mp.moving.any():
        return out
    t, T, moving = mp.t, len(mp.t), mp.moving
    valid = np.all(np.isfinite(acc[..., SUM_E2]), axis=1)  # (N,) runs with a full record
    out["overshoot"] = np.where(moving, np.clip(acc[..., MAX_PROGRESS] - 1, 0, None) * 100,
                                np.nan)

    def first_time(slot):
        k = acc[..., slot].astype(np.int64)
        return np.where(k >= 0, t[np.maximum(k, 0)], np.nan)

    out["rise_time"] = np.where(moving, first_time(K90) - first_time(K10), np.nan)
    last_out = acc[..., K_OUTSIDE].astype(np.int64)  # -1 if always inside
    t0 = mp.t0.reshape(-1, 1)
    settle = np.where(last_out + 1 < T, t[np.minimum(last_out + 1, T - 1)] - t0, np.nan)
    settle = np.where(last_out < 0, 0.0, settle)
    out["settling_time"] = np.where(moving, np.clip(settle, 0, None), np.nan)
    for name in STEP_METRICS:
        out[name][~valid] = np.nan
    return out
