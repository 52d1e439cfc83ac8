"""The compiled closed loop: the same sampled-data simulation as
:func:`pumactl.sim.loop.simulate`, for the laws that declare a kernel law, in one
numba kernel.

Why a second implementation: the numpy loop pays about 1 us of interpreter
overhead per array operation, so a single 10 s run costs over a second and a
batch tops out near 3e5 run-steps/s. Here every batch member runs its whole
time loop in compiled code, members in parallel threads.

What keeps it one model: this module owns only the loop (sampling, noise,
zero-order hold, divergence, records). The plant's dynamics are
:mod:`pumactl.plant.compiled` (the plant's own coefficient matrix, not a
restatement), and the control laws are :mod:`pumactl.control.lanes`,
selected by the controller's ``kernel_law()``. Tests hold this loop to the
numpy loop to 1e-12 rad over a batch of varied scenarios.

numba compiles the kernel on first use and caches it on disk; later
processes load it in a fraction of a second.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from pumactl.control.compiled import LAWS, PARAMETERS
from pumactl.control.lanes import DECAY, GAINS, LAM, REF_Q
from pumactl.plant.compiled import available, kernel_array, numba, sparse
from pumactl.plant.lanes import LANES, MIN_LANES
from pumactl.sim import measure as measure_
from pumactl.sim.measure import MetricSetup
from pumactl.sim.result import SimResult, sample_times

if numba is not None:
    from numba import njit

    from pumactl.control.lanes import (
        fixed_law_lanes,
        fuzzy_law_lanes,
        gather_gains,
        gather_reference,
        tune_lanes,
    )
    from pumactl.plant.compiled import rk4_period, rk4_scratch, terms
    from pumactl.plant.lanes import lane_scratch, rk4_period_lanes, terms_lanes
    from pumactl.sim.measure import accumulate, accumulate_lanes

INJECT = {"none": 0, "torque": 1, "position": 2}

__all__ = ["INJECT", "OwnLoop", "available", "is_compiled_on_disk", "simulate_compiled"]


def is_compiled_on_disk() -> bool:
    """Whether the kernel's numba cache exists (else the next run compiles it: about a
    minute on 2 cores, the lanes included).

    Reads numba's cache index path, a private detail: any surprise counts as cached,
    so that the only effect of this check, a notice, is never wrong twice.
    """
    if numba is None:
        return True
    try:
        from pathlib import Path

        return Path(_loop._cache._cache_file._index_path).exists()
    except Exception:  # noqa: BLE001 - a notice is not worth a crash
        return True


if numba is not None:
    # The steps every compiled loop takes around its law, shared with the loops that
    # controllers bring (pumactl.sim.kernel.OwnLoop, e.g. hdl_gen.compiled_loop).

    # inline: they run every period, and a call across compiled functions is not free
    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def record_period(i, k, q, v, tau, s, rec_q, rec_v, rec_tau, rec_s):
        """Write member ``i``'s sample ``k`` into the records, member-major (N, T, 3)
        for locality."""
        for j in range(3):
            rec_q[i, k, j] = q[j]
            rec_v[i, k, j] = v[j]
            rec_tau[i, k, j] = tau[j]
            rec_s[i, k, j] = s[j]

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def record_lane(i, k, l, q, v, tau, s, rec_q, rec_v, rec_tau, rec_s):
        """:func:`record_period` of member ``i`` from lane ``l`` of (3, W) rows."""
        for j in range(3):
            rec_q[i, k, j] = q[j, l]
            rec_v[i, k, j] = v[j, l]
            rec_tau[i, k, j] = tau[j, l]
            rec_s[i, k, j] = s[j, l]

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def measure_period(i, k, T, t, q, tau, s, rq, ri, e_true, acc, k_tail, k_after, m_start,
                       m_den, has_step, band, deadband, hf_win, hf_lo):
        """Fold member ``i``'s sample ``k`` into its metric accumulators, and keep the
        post-transient torque for the HF metric (column ``i - hf_lo`` of ``hf_win``, time
        major: (window, runs, 3), so that a block's runs write one stream, not one each)."""
        for j in range(3):
            e_true[j] = q[j] - rq[k, ri, j]
        accumulate(acc[i], k, T, t[k], e_true, q, tau, s, k_tail, k_after, m_start[i],
                   m_den[i], has_step, band, deadband)
        if k >= k_after:
            for j in range(3):
                hf_win[k - k_after, i - hf_lo, j] = tau[j]

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def flush_lane(lacc, l, acc_i):
        """Lane ``l``'s accumulators (3, SLOTS, W) into its run's (3, SLOTS)."""
        for j in range(3):
            for slot in range(acc_i.shape[1]):
                acc_i[j, slot] = lacc[j, slot, l]

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def first_out_of_bounds(q, v, max_q, max_qd):
        """The first offending of q1..q3, qd1..qd3 (0..2), or -1 if within the bounds (a
        NaN is out of them)."""
        for j in range(3):
            if not (abs(q[j]) <= max_q):
                return j
        for j in range(3):
            if not (abs(v[j]) <= max_qd):
                return j
        return -1

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def any_out_of_bounds(q, v, active, max_q, max_qd):
        """Whether an active lane of (3, W) ``q``, ``v`` left the bounds (a NaN does): one
        vector pass over the block, so that the lane by lane test runs only then."""
        count = 0
        for j in range(3):
            for l in range(q.shape[1]):
                inside = (abs(q[j, l]) <= max_q) & (abs(v[j, l]) <= max_qd)
                count += 1 if (active[l] & ~inside) else 0
        return count > 0

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def record_block(i, k, l, q, v, tau, s, rec_q, rec_v, rec_tau, rec_s, rec_x, x_slots,
                     fz_state, th, gains):
        """Member ``i``'s sample ``k`` from lane ``l``: the series, and the law's recorded
        signals in their ``rec_x`` slots (F, the consequents' norm, lambda)."""
        record_lane(i, k, l, q, v, tau, s, rec_q, rec_v, rec_tau, rec_s)
        if x_slots[0] >= 0:
            for j in range(3):
                rec_x[x_slots[0], i, k, j] = fz_state[2, j, l]  # F
        if x_slots[1] >= 0:
            for j in range(3):
                sq = 0.0
                for m in range(th.shape[1]):
                    for r in range(th.shape[3]):
                        sq += th[l, m, j, r] * th[l, m, j, r]
                rec_x[x_slots[1], i, k, j] = np.sqrt(sq)
        if x_slots[2] >= 0:
            for j in range(3):
                rec_x[x_slots[2], i, k, j] = gains[LAM, j, l]

    @njit(cache=True, nogil=True, error_model="numpy")
    def mark_diverged(i, k, bad, T, t, diverged_time, diverged_joint, valid, record, rec_q,
                      rec_v, rec_tau, rec_s, rec_x, measure, acc, k_tail, k_after, m_start,
                      m_den, has_step, band, deadband, hf_win, hf_lo):
        """Member ``i`` left its bounds (joint ``bad``) in the period that ends at
        ``t[k + 1]``: mark it diverged there, and make every later sample NaN in the
        records and the metrics (as the reference loop records them)."""
        diverged_time[i] = t[k + 1]
        diverged_joint[i] = bad + 1
        valid[i] = k + 1
        nan3 = np.full(3, np.nan)
        for kk in range(k + 1, T):  # nothing is recorded past a divergence
            if record:
                record_period(i, kk, nan3, nan3, nan3, nan3, rec_q, rec_v, rec_tau, rec_s)
                for x in range(rec_x.shape[0]):
                    for j in range(3):
                        rec_x[x, i, kk, j] = np.nan
            if measure:  # the metrics see NaN samples, as the reference does
                accumulate(acc[i], kk, T, t[kk], nan3, nan3, nan3, nan3, k_tail, k_after,
                           m_start[i], m_den[i], has_step, band, deadband)
                if kk >= k_after:
                    for j in range(3):
                        hf_win[kk - k_after, i - hf_lo, j] = np.nan


if numba is not None:

    @njit(cache=True, nogil=True, error_model="numpy")
    def _loop(t, rate, substeps, plant, law_arrays, drive, start, records, metrics, outcome,
              hf_win, hf_lo, first, last, lanes):
        """Members first..last-1; threads run disjoint ranges (the GIL is released).

        The bundles are :class:`PlantArrays`, :class:`LawArrays`, :class:`Drive`,
        :class:`Start`, :class:`Records`, :class:`MetricState` and :class:`Outcome`.
        A block gathers its lanes' gains, lambda included (the tuner rewrites the lanes'
        copy, never ``lam``); ``record`` says whether to write the series (else they are
        (1, 1, 3) dummies); ``measure`` whether to fold every sample into ``acc``
        (N, 3, SLOTS) and keep the post-transient torque in ``hf_win`` (columns
        ``i - hf_lo``).

        Members go in blocks of ``lanes`` (:mod:`pumactl.plant.lanes`), and each period
        runs in lanes: the block's measured states; the law's model terms at them, the
        tuner and the law (:mod:`pumactl.control.lanes`); the streamed metrics; the
        plant's RK4 period. Only the records and the divergence checks go member by
        member. ``lanes`` divides ``last - first``: the kernel passes a whole block as
        the range (``lanes = last - first``), or ``lanes = 1`` (fewer members than
        ``MIN_LANES``), a block of one per member: the plant's scalar RK4 step and the
        model's scalar terms, the same arithmetic in the same order, so the same bits. A
        diverged member's lane is flushed and left quiet.
        """
        pk, pj, pw, visc, coul, cvel, friction = plant
        (mk, mj, mw, law, lam, K, A, inv_phi, Kp, Kd, gain_dt, decay, velocity_difference,
         tune, tune_every, tune_consts, lam_min, lam_max, fz_int, fz_real, fz_x,
         n_rules) = law_arrays
        rq, rqd, rqdd, levels, level_index, inject, limit, has_limit = drive
        max_q, max_qd, q0, qd0 = start
        record, rec_q, rec_v, rec_tau, rec_s, rec_x, x_slots = records
        measure, acc, k_tail, k_after, m_start, m_den, has_step, band, deadband = metrics
        diverged_time, diverged_joint, valid = outcome
        T = t.shape[0]
        W = lanes
        hstep = 1.0 / rate / substeps
        n_est = fz_int[0]
        nnz = pk.shape[0]
        shared_ref = rq.shape[1] == 1
        # the plant's lanes
        ql = np.empty((3, W))
        vl = np.empty((3, W))
        applied = np.zeros((3, W))
        wl = np.empty((nnz, W))
        viscl = np.empty((3, W))
        coull = np.empty((3, W))
        lphi, lout, lst, la = lane_scratch(W)
        # the scalar plant, for a block of one
        qi = np.empty(3)
        vi = np.empty(3)
        ai = np.empty(3)
        sphi, sout, shb, srhs, sst, sa = rk4_scratch()
        # the law's lanes: the measured state, the model's terms there, gains, reference
        model = law != 4 or not fz_int[3]
        qml = np.zeros((3, W))
        vml = np.zeros((3, W))
        mwl = np.empty((mk.shape[0], W))
        mphi = np.empty((16, W))
        mout = np.zeros((39, W))
        gains = np.empty((GAINS, 3, W))
        ref = np.empty((3, 3, W))
        law_scratch = np.empty((5, 3, W))
        tau_l = np.zeros((3, W))
        s_l = np.zeros((3, W))
        limit_l = np.empty((3, W))
        # each lane's own law state: the velocity difference's and the tuner's memory,
        # the fuzzy estimators' consequents, filtered acceleration, last velocity and F
        q_prev = np.empty((3, W))
        edot_prev = np.zeros((3, W))
        th = np.empty((W, max(n_est, 1), 3, max(n_rules, 1)))
        fz_state = np.empty((3, 3, W))
        xin = np.empty((max(n_est, 1), 3, W))
        rule = np.empty((max(n_est, 1), 3, W))
        weight = np.empty((max(n_est, 1), 4, 3, W))
        member = np.empty(W, dtype=np.int64)
        active = np.empty(W, dtype=np.bool_)
        # the streamed metrics in lanes too: accumulators (3, SLOTS, W), the samples
        lacc = np.zeros((3, acc.shape[2], W))
        e_l = np.zeros((3, W))
        start_l = np.ones((3, W))
        den_l = np.ones((3, W))
        for base in range(first, last, W):
            for l in range(W):
                i = base + l
                member[l] = i
                active[l] = True
                for j in range(3):
                    ql[j, l] = q0[i, j]
                    vl[j, l] = qd0[i, j]
                    viscl[j, l] = visc[i, j]
                    coull[j, l] = coul[i, j]
                    limit_l[j, l] = limit[i, j]
                    applied[j, l] = 0.0
                row = 0 if pw.shape[0] == 1 else i
                for n in range(nnz):
                    wl[n, l] = pw[row, n]
                row = 0 if mw.shape[0] == 1 else i
                for n in range(mk.shape[0]):
                    mwl[n, l] = mw[row, n]
                if measure:
                    for j in range(3):
                        start_l[j, l] = m_start[i, j]
                        den_l[j, l] = m_den[i, j]
                        for slot in range(acc.shape[2]):
                            lacc[j, slot, l] = acc[i, j, slot]
            gather_gains(member, lam, K, A, inv_phi, Kp, Kd, gain_dt, decay, lam_min, lam_max,
                         gains)
            any_decay = False
            for l in range(W):
                for j in range(3):
                    any_decay = any_decay or gains[DECAY, j, l] != 1.0
            th[:] = 0.0
            fz_state[:] = 0.0
            tune_primed = False   # the block's lanes start together: one flag for all
            fz_primed = False
            n_active = W
            for k in range(T):
                row = level_index[k]  # the disturbance's sample (no row view: hot)
                for l in range(W):  # what the controller measures
                    for j in range(3):
                        qml[j, l] = (ql[j, l] + levels[row, member[l], j] if inject == 2
                                     else ql[j, l])
                if velocity_difference:
                    for j in range(3):
                        for l in range(W):
                            vml[j, l] = 0.0 if k == 0 else (qml[j, l] - q_prev[j, l]) * rate
                            q_prev[j, l] = qml[j, l]
                else:
                    for j in range(3):
                        for l in range(W):
                            vml[j, l] = vl[j, l]
                # --- the control law in lanes: pumactl.control.lanes, as the class declared
                gather_reference(rq, rqd, rqdd, k, member, shared_ref, ref)
                if model and W == 1:  # a block of one: the scalar terms, the same sums
                    for j in range(3):
                        qi[j] = qml[j, 0]
                    terms(qi, mk, mj, mw[0] if mw.shape[0] == 1 else mw[member[0]], sphi,
                          sout)
                    for n in range(39):
                        mout[n, 0] = sout[n]
                elif model:
                    terms_lanes(qml, mk, mj, mwl, mphi, mout)
                if tune:  # lambda tuning (eqs. 104-106) before the law reads lambda
                    tune_primed = tune_lanes(k, tune_every, tune_consts, qml, vml, ref, gains,
                                             edot_prev, tune_primed)
                if law == 4:
                    fuzzy_law_lanes(qml, vml, ref, gains, mout, law_scratch, fz_int, fz_real,
                                    fz_x, th, xin, fz_state, fz_primed, any_decay, rule,
                                    weight, tau_l, s_l)
                    fz_primed = True
                else:
                    fixed_law_lanes(law, qml, vml, ref, gains, mout, law_scratch, tau_l, s_l)
                if has_limit:
                    for j in range(3):
                        for l in range(W):
                            tau_l[j, l] = min(limit_l[j, l], max(-limit_l[j, l], tau_l[j, l]))
                if record:
                    for l in range(W):
                        if active[l]:
                            record_block(member[l], k, l, ql, vl, tau_l, s_l, rec_q, rec_v,
                                         rec_tau, rec_s, rec_x, x_slots, fz_state, th, gains)
                if measure and k >= k_after:
                    for l in range(W):
                        if active[l]:
                            for j in range(3):
                                hf_win[k - k_after, member[l] - hf_lo, j] = tau_l[j, l]
                for j in range(3):  # a quiet lane (a diverged run's) gets no torque
                    for l in range(W):
                        torque = (tau_l[j, l] + levels[row, member[l], j] if inject == 1
                                  else tau_l[j, l])
                        applied[j, l] = torque if active[l] else 0.0
                if measure:
                    for j in range(3):
                        for l in range(W):
                            e_l[j, l] = ql[j, l] - ref[REF_Q, j, l]
                    accumulate_lanes(lacc, k, T, t[k], e_l, ql, tau_l, s_l, k_tail, k_after,
                                     start_l, den_l, has_step, band, deadband)
                if k == T - 1:
                    break
                if W == 1:  # one member: the scalar step (a lane of one is slower)
                    i = member[0]
                    for j in range(3):
                        qi[j] = ql[j, 0]
                        vi[j] = vl[j, 0]
                        ai[j] = applied[j, 0]
                    rk4_period(qi, vi, ai, substeps, hstep, pk, pj,
                               pw[0] if pw.shape[0] == 1 else pw[i], visc[i], coul[i], cvel,
                               friction, sphi, sout, shb, srhs, sst, sa)
                    for j in range(3):
                        ql[j, 0] = qi[j]
                        vl[j, 0] = vi[j]
                else:
                    rk4_period_lanes(ql, vl, applied, substeps, hstep, pk, pj, wl, viscl,
                                     coull, cvel, friction, lphi, lout, lst, la)
                if any_out_of_bounds(ql, vl, active, max_q, max_qd):  # then which
                    for l in range(W):
                        if not active[l]:
                            continue
                        for j in range(3):
                            qi[j] = ql[j, l]
                            vi[j] = vl[j, l]
                        bad = first_out_of_bounds(qi, vi, max_q, max_qd)
                        if bad < 0:
                            continue
                        if measure:  # its sums so far, before the NaN samples
                            flush_lane(lacc, l, acc[member[l]])
                        mark_diverged(member[l], k, bad, T, t, diverged_time, diverged_joint,
                                      valid, record, rec_q, rec_v, rec_tau, rec_s, rec_x,
                                      measure, acc, k_tail, k_after, m_start, m_den, has_step,
                                      band, deadband, hf_win, hf_lo)
                        active[l] = False
                        n_active -= 1
                        for j in range(3):  # a quiet lane from here (its values are unused)
                            ql[j, l] = 0.0
                            vl[j, l] = 0.0
                            applied[j, l] = 0.0
                if n_active == 0:
                    break
            if measure:
                for l in range(W):
                    if active[l]:
                        flush_lane(lacc, l, acc[member[l]])


# The loop's arguments, in typed bundles (named fields: a new one cannot shift the others).
# numba takes them as named tuples; the loop unpacks them on entry, so they cost nothing.
class PlantArrays(NamedTuple):
    """The plant: sparse dynamics (``sparse(coefficients)``), friction per member."""

    pk: np.ndarray
    pj: np.ndarray
    pw: np.ndarray
    visc: np.ndarray         # (N, 3) viscous friction
    coul: np.ndarray         # (N, 3) Coulomb friction
    cvel: float              # the Coulomb term's smoothing velocity, rad/s
    friction: bool


class LawArrays(NamedTuple):
    """The kernel's own law (``pumactl.control.compiled``): its model, gains, tuner and
    fuzzy estimator bank (unused parts as small dummies)."""

    mk: np.ndarray
    mj: np.ndarray
    mw: np.ndarray
    law: int                 # LAWS[...]
    lam: np.ndarray          # (N, 3) lambda at the start (the tuner works on a copy)
    K: np.ndarray
    A: np.ndarray
    inv_phi: np.ndarray
    Kp: np.ndarray
    Kd: np.ndarray
    gain_dt: np.ndarray
    decay: np.ndarray
    velocity_difference: bool
    tune: bool
    tune_every: int
    tune_consts: np.ndarray
    lam_min: np.ndarray
    lam_max: np.ndarray
    fz_int: np.ndarray
    fz_real: np.ndarray
    fz_x: np.ndarray
    n_rules: int


class Drive(NamedTuple):
    """What drives the loop: the reference (T, N or 1, 3), the disturbance, the limit."""

    rq: np.ndarray
    rqd: np.ndarray
    rqdd: np.ndarray
    levels: np.ndarray
    level_index: np.ndarray
    inject: int              # INJECT[...]
    limit: np.ndarray        # (N, 3) torque limit, N m
    has_limit: bool


class Start(NamedTuple):
    """Where the members start and the bounds that mark a divergence."""

    max_q: float
    max_qd: float
    q0: np.ndarray
    qd0: np.ndarray


class Records(NamedTuple):
    """The series the loop writes (``record``), or (1, 1, 3) dummies."""

    record: bool
    rec_q: np.ndarray
    rec_v: np.ndarray
    rec_tau: np.ndarray
    rec_s: np.ndarray
    rec_x: np.ndarray
    x_slots: np.ndarray      # rows of F, theta_norm, lambda in rec_x, or -1


class MetricState(NamedTuple):
    """The streamed metrics (``measure``): accumulators and the settling set-up."""

    measure: bool
    acc: np.ndarray
    k_tail: int
    k_after: int
    m_start: np.ndarray
    m_den: np.ndarray
    has_step: bool
    band: float
    deadband: float


class Outcome(NamedTuple):
    """Per member: when and at which joint it diverged, and its valid samples."""

    diverged_time: np.ndarray
    diverged_joint: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class OwnLoop:
    """A controller's own compiled loop, for a law the kernel's dispatch does not hold
    (the FPGA plugin's bit-true integer datapath, generated per design).

    ``loop`` takes the kernel loop's arguments with :class:`LawArrays` replaced by
    ``prepare(n)``'s own bundle; it records ``signals`` (a subset of ``F``,
    ``theta_norm``, ``lambda``) in the kernel's slots; ``finish()`` hands what the loop
    accumulated back to the controller.
    """

    loop: Callable
    prepare: Callable[[int], tuple]
    signals: tuple[str, ...] = ()
    finish: Callable[[], None] | None = None  # called once the batch has run


def _per_member(x, n: int) -> np.ndarray:
    """A scalar, (3,) or (N, 3) value as a contiguous (N, 3) float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))


def _kernel_parameters(law, controller, n: int) -> dict:
    """The law's arrays in the kernel's argument order: gains (N, 3), the tuner's
    constants and the fuzzy estimator's, with unused ones as small dummies."""
    g = {name: _per_member(law.params.get(name, 1.0), n) for name in PARAMETERS}
    tuner = law.tuner
    if tuner is None:
        tuning = (False, 1, np.zeros(4), g["lambda"], g["lambda"])
    else:
        tuning = (True, int(tuner.every),
                  np.array([tuner.r_min, tuner.alpha_min, tuner.alpha_max, tuner.eps]),
                  _per_member(tuner.lambda_min, n), _per_member(tuner.lambda_max, n))
    fz = law.fuzzy
    if fz is None:
        fuzzy = (np.zeros(6, dtype=np.int64), np.zeros(5), np.zeros((2, 1)), 0)
    else:
        fuzzy = (np.array([len(fz.inputs), fz.q_sets, fz.x_sets, fz.model_free, fz.adapt, 0,
                           *fz.inputs], dtype=np.int64),
                 np.array([fz.theta_max, fz.accel_gain, fz.q_low, fz.q_inv,
                           float(controller.rate)]),
                 np.ascontiguousarray(np.array([fz.x_low, fz.x_inv], dtype=float)
                                      .reshape(2, -1)),
                 fz.q_sets * fz.x_sets)
    return {"gains": tuple(g[name] for name in PARAMETERS), "tuning": tuning, "fuzzy": fuzzy}


def simulate_compiled(plant, controller, reference, disturbance, settings, q0, qd0,
                      torque_limit, threads: int = 0, *, keep_series: bool = True,
                      metrics: MetricSetup | None = None, own=None):
    """Run the loop in the kernel; the arguments and result are those of ``simulate``
    (``threads``: kernel threads over the batch, 0 for one per core; ``keep_series``:
    write the time series; ``metrics``: accumulate the metrics while running).

    ``own``: a controller's own compiled loop (:class:`OwnLoop`) instead of the kernel's
    law dispatch; the sampling, plant, records, metrics and divergence are this
    function's either way."""
    t = sample_times(settings.duration, controller.rate)
    T = len(t)
    q0 = np.ascontiguousarray(np.array(q0, dtype=float, ndmin=2))
    qd0 = np.ascontiguousarray(np.array(qd0, dtype=float, ndmin=2))
    n = q0.shape[0]

    def ref(x) -> np.ndarray:
        return np.ascontiguousarray(x if x.ndim == 3 else x[:, None, :])

    if own is None:
        law = controller.kernel_law()
        kp = _kernel_parameters(law, controller, n)
        mk, mj, mw = sparse(controller.model.coefficients)
        loop = _loop
        law_args = LawArrays(mk, mj, mw, LAWS[law.law], *kp["gains"],
                             controller.velocity == "difference", *kp["tuning"],
                             *kp["fuzzy"])
        signals = law.signals
    else:
        loop, law_args, signals = own.loop, own.prepare(n), own.signals
    pk, pj, pw = sparse(plant.coefficients)
    slots = np.array([signals.index(x) if x in signals else -1
                      for x in ("F", "theta_norm", "lambda")], dtype=np.int64)
    shape = (n, T, 3) if keep_series else (1, 1, 3)
    rec = [np.empty(shape) for _ in range(4)]  # the kernel writes every entry
    rec_x = np.empty((len(signals),) + shape)
    limit = _per_member(torque_limit if torque_limit is not None else np.inf, n)
    measure = metrics is not None
    if measure:
        acc = measure_.start_accumulators(n)
        m_args = (acc, metrics.k_tail, metrics.k_after, metrics.start, metrics.denominator,
                  metrics.has_step, float(metrics.band), float(metrics.deadband))
        window = T - metrics.k_after
        hf = np.full((n, 3), np.nan)
    else:
        acc = np.zeros((1, 3, measure_.SLOTS))
        m_args = (acc, T, T, np.zeros((1, 3)), np.ones((1, 3)), False, 0.0, 0.0)
        window = 0
    diverged_time = np.full(n, np.nan)
    diverged_joint = np.zeros(n, dtype=np.int64)
    valid = np.full(n, T, dtype=np.int64)
    bundles = (
        PlantArrays(pk, pj, pw, _per_member(plant.viscous, n), _per_member(plant.coulomb, n),
                    float(plant.coulomb_velocity), bool(plant.has_friction)),
        law_args,
        Drive(ref(reference.q), ref(reference.qd), ref(reference.qdd),
              np.ascontiguousarray(disturbance.levels), disturbance.index.astype(np.int64),
              INJECT[disturbance.inject], limit, torque_limit is not None),
        Start(float(settings.max_abs_q), float(settings.max_abs_qd), q0, qd0),
        Records(keep_series, *rec, rec_x, slots),
        MetricState(measure, *m_args),
        Outcome(diverged_time, diverged_joint, valid))
    # one type per argument, so one compilation
    args = (t, float(controller.rate), int(settings.substeps),
            *(type(b)(*(kernel_array(a) for a in b)) for b in bundles))
    threads = max(1, min(threads or os.cpu_count() or 1, n))
    # Runs go in blocks that the threads take as they come free (a noisy core does not
    # hold the other up). A block is the runs one pass of the loop advances in lanes:
    # up to LANES, and no more than a thread's share, so that every thread has work. It
    # holds its runs' torque windows for the HF metric: fewer runs when their windows
    # and the spectrum's temporaries (~6 windows) would pass sim.max_memory_mb over all
    # threads.
    block = max(1, min(LANES, -(-n // threads)))
    if measure:
        fits = int(settings.max_memory_mb * 2**20 // max(6 * 3 * 8 * window * threads, 1))
        block = max(1, min(block, fits))
    dt = t[1] - t[0]

    def run_block(lo: int, hi: int) -> None:
        # time-major: 32 runs in lanes writing 96 separate rows each period ran out of
        # prefetch streams and TLB entries (the metrics cost twice as much)
        hf_win = np.empty((max(window, 1), hi - lo, 3) if measure else (1, 1, 3))
        if own is not None:
            loop(*args, hf_win, lo, lo, hi)
        else:  # the block in lanes, or run by run when too few to pay for lanes
            loop(*args, hf_win, lo, lo, hi, hi - lo if hi - lo >= MIN_LANES else 1)
        for a in range(lo, hi, measure_.HF_SPECTRA) if measure else ():
            b = min(hi, a + measure_.HF_SPECTRA)
            runs = np.ascontiguousarray(hf_win[:window, a - lo:b - lo].transpose(1, 2, 0))
            hf[a:b] = measure_.hf_torque_rms(runs, dt, metrics.cutoff)

    blocks = [(lo, min(n, lo + block)) for lo in range(0, n, block)]
    if threads == 1:
        for lo, hi in blocks:
            run_block(lo, hi)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            for future in [pool.submit(run_block, lo, hi) for lo, hi in blocks]:
                future.result()
    if own is not None and own.finish is not None:
        own.finish()
    status = np.where(np.isnan(diverged_time), "ok", "diverged")
    measured = (acc, hf) if measure else None
    if not keep_series:
        return SimResult(t, None, None, reference.q, reference.qd, None, None, None,
                         disturbance.inject, status, diverged_time, diverged_joint.astype(int),
                         valid.astype(int), {}, measured)
    # SimResult is time-major: (T, N, 3) views of the member-major records
    rec_q, rec_v, rec_tau, rec_s = (np.swapaxes(r, 0, 1) for r in rec)
    extras = {name: np.swapaxes(rec_x[x], 0, 1) for x, name in enumerate(signals)}
    dist = disturbance.at_samples()
    for i in np.nonzero(valid < T)[0]:
        dist[valid[i]:, i] = np.nan  # as the records: nothing past a divergence
    return SimResult(t, rec_q, rec_v, reference.q, reference.qd, rec_tau, rec_s, dist,
                     disturbance.inject, status, diverged_time, diverged_joint.astype(int),
                     valid.astype(int), extras, measured)
