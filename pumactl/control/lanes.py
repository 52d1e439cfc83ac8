"""The compiled control laws, for W runs at once in SIMD lanes (structure of arrays).

Each law is the compiled counterpart of a controller class's ``law``, with a lane
axis last on every array: the measured state ``qm``, ``vm`` is (3, W), a run's gains
are lane columns of (3, W) rows, the model's terms (39, W) come from
:func:`pumactl.plant.lanes.terms_lanes`. The compiled loop (:mod:`pumactl.sim.kernel`)
calls them once per period for a block of runs. Tests hold every law to the numpy
loop's to 1e-12 rad.

**A run's bits do not depend on its lane, block or batch.** Each lane performs the
same operations in the same order (a branch on a sample becomes a select), and numba
compiles without fast-math: no reassociation and no fused multiply-add, so a vector
lane rounds as the scalar unit does, and a block of one (compiled to scalar code)
gives the same bits as a lane of 32 (``tests/test_kernel.py``).

The fuzzy estimator bank reads and adapts four consequents per lane, at indices that
differ from lane to lane: those gathers and scatters stay scalar (AVX2 has no
scatter), while the memberships, the decay and everything around the bank run in
vector loops.
"""

from __future__ import annotations

import numpy as np

from pumactl.control.compiled import BOUNDARY_LAYER, PD_GRAVITY, SMC
from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

# Rows of the gains bundle (G, 3, W) that :func:`gather_gains` fills for a block
(LAM, K, A, INV_PHI, PD_KP, PD_KD, GAIN_DT, DECAY, LAM_MIN, LAM_MAX) = range(10)
GAINS = 10
# Rows of the reference bundle (3, 3, W): the position, velocity and acceleration
REF_Q, REF_QD, REF_QDD = range(3)

if numba is not None:

    @njit(cache=True, nogil=True, error_model="numpy")
    def gather_gains(member, lam, K, A, inv_phi, Kp, Kd, gain_dt, decay, lam_min, lam_max,
                     gains):
        """gains[g, j, l] = the (N, 3) gain ``g`` (in the order of the rows above) of run
        ``member[l]``, for every lane."""
        sources = (lam, K, A, inv_phi, Kp, Kd, gain_dt, decay, lam_min, lam_max)
        W = member.shape[0]
        g = 0
        for source in sources:  # a tuple of arrays of one type: unrolled by numba
            for l in range(W):
                for j in range(3):
                    gains[g, j, l] = source[member[l], j]
            g += 1

    @njit(cache=True, nogil=True, error_model="numpy")
    def gather_reference(rq, rqd, rqdd, k, member, shared, ref):
        """ref[:, j, l] = the reference (q, qd, qdd) of run ``member[l]`` at sample ``k``
        (row 0 for every lane when ``shared``)."""
        W = member.shape[0]
        for l in range(W):
            r = 0 if shared else member[l]
            for j in range(3):
                ref[REF_Q, j, l] = rq[k, r, j]
                ref[REF_QD, j, l] = rqd[k, r, j]
                ref[REF_QDD, j, l] = rqdd[k, r, j]

    @njit(cache=True, nogil=True, error_model="numpy")
    def sliding_lanes(qm, vm, ref, lam, s, qdr, qddr):
        """The sliding variable and the reference velocity and acceleration of every lane,
        as the sliding-mode laws define them (each (3, W))."""
        W = qm.shape[1]
        for j in range(3):
            for l in range(W):
                ej = qm[j, l] - ref[REF_Q, j, l]
                edj = vm[j, l] - ref[REF_QD, j, l]
                s[j, l] = edj + lam[j, l] * ej
                qdr[j, l] = ref[REF_QD, j, l] - lam[j, l] * ej
                qddr[j, l] = ref[REF_QDD, j, l] - lam[j, l] * edj

    @njit(cache=True, nogil=True, error_model="numpy")
    def model_torque_lanes(out, acc, v, qd, torque):
        """torque[:, l] = M acc + C(v, qd) + G of every lane, summed in the order of
        the laws (``christoffel_apply``'s order for the Christoffel
        term); ``out`` (39, W) the model's terms, the rest (3, W)."""
        W = out.shape[1]
        for l in range(W):
            v0, v1, v2 = v[0, l], v[1, l], v[2, l]
            d0, d1, d2 = qd[0, l], qd[1, l], qd[2, l]
            p00, p11, p22 = v0 * d0, v1 * d1, v2 * d2
            p01 = v0 * d1 + v1 * d0
            p02 = v0 * d2 + v2 * d0
            p12 = v1 * d2 + v2 * d1
            a0, a1, a2 = acc[0, l], acc[1, l], acc[2, l]
            for j in range(3):
                g = 9 + 9 * j
                cv = (out[g, l] * p00 + out[g + 4, l] * p11 + out[g + 8, l] * p22
                      + out[g + 1, l] * p01 + out[g + 2, l] * p02 + out[g + 5, l] * p12)
                torque[j, l] = (out[3 * j, l] * a0 + out[3 * j + 1, l] * a1
                                + out[3 * j + 2, l] * a2 + cv + out[36 + j, l])

    @njit(cache=True, nogil=True, error_model="numpy")
    def classical_law_lanes(law, qm, vm, ref, gains, out, scratch, tau, s):
        """tau and s (3, W) of law id ``law`` (smc, boundary layer, PD plus gravity,
        computed torque: ``LAWS``) for every lane, as the classes'
        ``law`` (``SlidingModeController``, ``BoundaryLayerSMC``, ``PDGravity``,
        ``ComputedTorque``). ``gains`` (G, 3, W) from
        :func:`gather_gains`, ``ref`` (3, 3, W) from :func:`gather_reference`, ``out``
        (39, W) the model's terms at ``qm``, ``scratch`` (5, 3, W)."""
        W = qm.shape[1]
        if law == SMC or law == BOUNDARY_LAYER:
            qdr, qddr, model = scratch[2], scratch[3], scratch[4]
            sliding_lanes(qm, vm, ref, gains[LAM], s, qdr, qddr)
            model_torque_lanes(out, qddr, qdr, vm, model)
            k_d, k_sw, inv_phi = gains[A], gains[K], gains[INV_PHI]
            for j in range(3):
                for l in range(W):
                    sj = s[j, l]
                    if law == SMC:
                        sw = 1.0 if sj > 0 else (-1.0 if sj < 0 else 0.0)
                    else:
                        sw = min(1.0, max(-1.0, sj * inv_phi[j, l]))
                    tau[j, l] = model[j, l] - k_d[j, l] * sj - k_sw[j, l] * sw
            return
        Kp, Kd = gains[PD_KP], gains[PD_KD]
        e, ed = scratch[0], scratch[1]
        for j in range(3):
            for l in range(W):
                e[j, l] = qm[j, l] - ref[REF_Q, j, l]
                ed[j, l] = vm[j, l] - ref[REF_QD, j, l]
                s[j, l] = ed[j, l] + (Kp[j, l] / Kd[j, l]) * e[j, l]
        if law == PD_GRAVITY:
            for j in range(3):
                for l in range(W):
                    tau[j, l] = out[36 + j, l] - Kp[j, l] * e[j, l] - Kd[j, l] * ed[j, l]
        else:  # computed torque
            acc = scratch[2]
            for j in range(3):
                for l in range(W):
                    acc[j, l] = ref[REF_QDD, j, l] - Kd[j, l] * ed[j, l] - Kp[j, l] * e[j, l]
            model_torque_lanes(out, acc, vm, vm, tau)

    @njit(cache=True, nogil=True, error_model="numpy")
    def lambda_tuning_lanes(k, every, consts, qm, vm, ref, gains, edot_prev, primed):
        """One sample of the lambda tuner for every lane, as
        :func:`~pumactl.control.compiled.lambda_tuning_step`: gains[LAM] rewritten in place.
        ``edot_prev`` (3, W) and ``primed`` (whether it holds a sample: the block's
        lanes start together, so one flag) are the tuner's memory; returns ``primed``."""
        if k % every != 0:
            return primed
        W = qm.shape[1]
        lam, lam_min, lam_max = gains[LAM], gains[LAM_MIN], gains[LAM_MAX]
        if primed:
            for j in range(3):
                for l in range(W):
                    e = qm[j, l] - ref[REF_Q, j, l]
                    ed = vm[j, l] - ref[REF_QD, j, l]
                    r_v = abs(ed) / max(abs(edot_prev[j, l]), consts[3])
                    alpha = e**2 - (r_v - consts[0]) ** 2 / (1 + abs(e)) + consts[0]
                    alpha = min(max(alpha, consts[1]), consts[2])
                    lam[j, l] = min(max(lam[j, l] * alpha, lam_min[j, l]), lam_max[j, l])
        for j in range(3):
            for l in range(W):
                edot_prev[j, l] = vm[j, l] - ref[REF_QD, j, l]
        return True

    @njit(cache=True, nogil=True, error_model="numpy")
    def bank_lanes(th, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gains, theta_max,
                   adapt, any_decay, F, rule, weight):
        """The fuzzy estimator bank of every lane, as
        :func:`~pumactl.control.compiled.fuzzy_member` run by run.

        ``th`` (W, E, 3, M) the consequents, updated in place; ``q`` (3, W), ``x``
        (E, 3, W) and ``s`` (3, W) the inputs; F (3, W) written. ``any_decay``: some
        lane's decay is not 1 (x * 1.0 is x, so the lanes whose decay is 1 may be
        multiplied too). Scratch: ``rule`` (E, 3, W) the first rule's index (a float,
        exact), ``weight`` (E, 4, 3, W).

        The phases keep the scalar order where it matters: the rule (e, j) is read
        before it decays and adapts, no rule reads another's consequents, and each
        lane's estimate sums its estimators in order.
        """
        W = q.shape[1]
        n_est = x.shape[0]
        M = th.shape[3]
        flat = th.reshape(-1)  # the consequent m of (l, e, j) at ((l E + e) 3 + j) M + m
        top = n_sets - 1
        q_top = q_sets - 1
        for j in range(3):  # the memberships, in vector loops (floor, not int(): AVX2 has
            for e in range(n_est):  # no vector conversion to int64; the same values)
                for l in range(W):
                    u = min(max((q[j, l] - q_low) * q_inv, 0.0), q_top)
                    iq = min(np.floor(u), q_top - 1)
                    tq = u - iq
                    v = min(max((x[e, j, l] - x_low[e]) * x_inv[e], 0.0), top)
                    ix = min(np.floor(v), top - 1)
                    tx = v - ix
                    rule[e, j, l] = iq * n_sets + ix
                    weight[e, 0, j, l] = (1.0 - tq) * (1.0 - tx)
                    weight[e, 1, j, l] = (1.0 - tq) * tx
                    weight[e, 2, j, l] = tq * (1.0 - tx)
                    weight[e, 3, j, l] = tq * tx
        for j in range(3):  # the estimate: four gathers per lane and estimator
            for l in range(W):
                F[j, l] = 0.0
            for e in range(n_est):
                for l in range(W):
                    at = ((l * n_est + e) * 3 + j) * M + np.int64(rule[e, j, l])
                    F[j, l] += (flat[at] * weight[e, 0, j, l]
                                + flat[at + 1] * weight[e, 1, j, l]
                                + flat[at + n_sets] * weight[e, 2, j, l]
                                + flat[at + n_sets + 1] * weight[e, 3, j, l])
        if not adapt:
            return
        gain_dt, decay = gains[GAIN_DT], gains[DECAY]
        if any_decay:
            for l in range(W):
                for e in range(n_est):
                    for j in range(3):
                        d = decay[j, l]
                        at = ((l * n_est + e) * 3 + j) * M
                        for m in range(M):
                            flat[at + m] *= d
        for e in range(n_est):  # the adaptation: four scatters per lane and estimator
            for j in range(3):
                for l in range(W):
                    g = gain_dt[j, l] * s[j, l]
                    at = ((l * n_est + e) * 3 + j) * M + np.int64(rule[e, j, l])
                    for c in range(4):
                        m = at + (c >> 1) * n_sets + (c & 1)
                        flat[m] = min(max(flat[m] - g * weight[e, c, j, l], -theta_max),
                                      theta_max)

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_law_lanes(qm, vm, ref, gains, out, scratch, fz_int, fz_real, fz_x, th, xin,
                        fz_state, primed, any_decay, rule, weight, tau, s):
        """tau and s (3, W) of the fuzzy-estimator SMC for every lane, as
        ``FuzzyEstimatorSMC.law``.

        ``fz_state`` (3, 3, W): the filtered acceleration, the last velocity (held once
        ``primed``: the block's lanes start together) and the estimate F; ``th``
        (W, E, 3, M) the consequents; ``xin`` (E, 3, W) scratch; ``out`` the model's
        terms when the law has a model. ``fz_int``, ``fz_real``, ``fz_x`` as for the
        scalar law."""
        W = qm.shape[1]
        qdr, qddr, model = scratch[2], scratch[3], scratch[4]
        qdd, qd_prev, F = fz_state[0], fz_state[1], fz_state[2]
        sliding_lanes(qm, vm, ref, gains[LAM], s, qdr, qddr)
        n_est = fz_int[0]
        if n_est > 0:
            if primed:  # the low-passed backward difference of the velocity
                for j in range(3):
                    for l in range(W):
                        raw = (vm[j, l] - qd_prev[j, l]) * fz_real[4]
                        qdd[j, l] = qdd[j, l] + fz_real[1] * (raw - qdd[j, l])
            for j in range(3):
                for l in range(W):
                    qd_prev[j, l] = vm[j, l]
            for m in range(n_est):
                code = fz_int[6 + m]
                source = vm if code == 0 else (qddr if code == 1 else qdd)
                for j in range(3):
                    for l in range(W):
                        xin[m, j, l] = source[j, l]
            bank_lanes(th, qm, xin, s, fz_real[2], fz_real[3], fz_int[1], fz_x[0], fz_x[1],
                       fz_int[2], gains, fz_real[0], fz_int[4] != 0, any_decay, F, rule,
                       weight)
        else:
            for j in range(3):
                for l in range(W):
                    F[j, l] = 0.0
        k_d, k_sw, inv_phi = gains[A], gains[K], gains[INV_PHI]
        for j in range(3):
            for l in range(W):
                sj = s[j, l]
                sw = min(1.0, max(-1.0, sj * inv_phi[j, l]))
                tau[j, l] = F[j, l] - k_d[j, l] * sj - k_sw[j, l] * sw
        if not fz_int[3]:
            model_torque_lanes(out, qddr, qdr, vm, model)
            for j in range(3):
                for l in range(W):
                    tau[j, l] += model[j, l]
