"""The steps every compiled loop takes around its law, once per control period: the
records, the streamed metrics, the bounds and the divergence.

A declared API (:data:`__all__`): the kernel's lane loop (:mod:`pumactl.sim.kernel.loop`)
and the loops controllers bring (:class:`pumactl.sim.kernel.OwnLoop`, the FPGA plugin's
generated integer loop) call these, and the plugin's code cache keys its entries on this
module's source.
"""

from __future__ import annotations

import numpy as np

from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

    from pumactl.sim.measure import accumulate

__all__ = ["any_out_of_bounds", "first_out_of_bounds", "flush_lane", "mark_diverged",
           "measure_period", "record_lane", "record_period"]

if numba is not None:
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
