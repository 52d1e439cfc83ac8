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

from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

# Rows of the reference bundle (3, 3, W): the position, velocity and acceleration
REF_Q, REF_QD, REF_QDD = range(3)

if numba is not None:

    @njit(cache=True, nogil=True, error_model="numpy")
    def gather_gains(member, stack, gains):
        """gains[g, j, l] = stack[g, member[l], j]: the (G, N, n) gains of the runs in the
        lanes."""
        for g in range(stack.shape[0]):
            for l in range(member.shape[0]):
                for j in range(stack.shape[2]):
                    gains[g, j, l] = stack[g, member[l], j]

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
    def scratch_state(W, ints, reals):
        """The ``init`` of the classical laws: their scratch rows, (5, 3, W)."""
        return (np.zeros((5, 3, W)),)

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def sliding_mode_lanes(qm, vm, ref, gains, out, scratch, boundary, tau, s):
        """tau and s (3, W) of ``SlidingModeController`` (``boundary`` False: sgn(s)) or
        ``BoundaryLayerSMC`` (sat(s / phi)) in every lane; gains (lambda, K, A[, inv_phi])."""
        W = qm.shape[1]
        qdr, qddr, model = scratch[2], scratch[3], scratch[4]
        sliding_lanes(qm, vm, ref, gains[0], s, qdr, qddr)
        model_torque_lanes(out, qddr, qdr, vm, model)
        k_sw, k_d = gains[1], gains[2]
        for j in range(3):
            for l in range(W):
                sj = s[j, l]
                if boundary:
                    sw = min(1.0, max(-1.0, sj * gains[3, j, l]))
                else:
                    sw = 1.0 if sj > 0 else (-1.0 if sj < 0 else 0.0)
                tau[j, l] = model[j, l] - k_d[j, l] * sj - k_sw[j, l] * sw

    @njit(cache=True, nogil=True, error_model="numpy")
    def smc_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``SlidingModeController``: gains (lambda, K, A)."""
        sliding_mode_lanes(qm, vm, ref, gains, out, state[0], False, tau, s)

    @njit(cache=True, nogil=True, error_model="numpy")
    def boundary_layer_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``BoundaryLayerSMC``: gains (lambda, K, A, inv_phi)."""
        sliding_mode_lanes(qm, vm, ref, gains, out, state[0], True, tau, s)

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def pd_errors(qm, vm, ref, Kp, Kd, e, ed, s):
        """e, edot and s = edot + (Kp / Kd) e of the PD laws, (3, W) each."""
        for j in range(3):
            for l in range(qm.shape[1]):
                e[j, l] = qm[j, l] - ref[REF_Q, j, l]
                ed[j, l] = vm[j, l] - ref[REF_QD, j, l]
                s[j, l] = ed[j, l] + (Kp[j, l] / Kd[j, l]) * e[j, l]

    @njit(cache=True, nogil=True, error_model="numpy")
    def pd_gravity_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``PDGravity``: gains (Kp, Kd)."""
        Kp, Kd = gains[0], gains[1]
        e, ed = state[0][0], state[0][1]
        pd_errors(qm, vm, ref, Kp, Kd, e, ed, s)
        for j in range(3):
            for l in range(qm.shape[1]):
                tau[j, l] = out[36 + j, l] - Kp[j, l] * e[j, l] - Kd[j, l] * ed[j, l]

    @njit(cache=True, nogil=True, error_model="numpy")
    def computed_torque_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``ComputedTorque``: gains (Kp, Kd)."""
        Kp, Kd = gains[0], gains[1]
        e, ed, acc = state[0][0], state[0][1], state[0][2]
        pd_errors(qm, vm, ref, Kp, Kd, e, ed, s)
        for j in range(3):
            for l in range(qm.shape[1]):
                acc[j, l] = ref[REF_QDD, j, l] - Kd[j, l] * ed[j, l] - Kp[j, l] * e[j, l]
        model_torque_lanes(out, acc, vm, vm, tau)

    @njit(cache=True, nogil=True, error_model="numpy")
    def lambda_tuning_lanes(k, every, consts, qm, vm, ref, lam, lam_min, lam_max, edot_prev,
                            primed):
        """One sample of the lambda tuner for every lane, as
        :func:`~pumactl.control.compiled.lambda_tuning_step`: ``lam`` (3, W), the lanes'
        gain row, rewritten in place within ``lam_min`` and ``lam_max``.
        ``edot_prev`` (3, W) and ``primed`` (whether it holds a sample: the block's
        lanes start together, so one flag) are the tuner's memory; returns ``primed``."""
        if k % every != 0:
            return primed
        W = qm.shape[1]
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
    def bank_lanes(th, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gain_dt, decay,
                   theta_max, adapt, any_decay, F, rule, weight):
        """The fuzzy estimator bank of every lane, as
        :func:`~pumactl.control.compiled.fuzzy_member` run by run.

        ``th`` (W, E, 3, M) the consequents, updated in place; ``q`` (3, W), ``x``
        (E, 3, W) and ``s`` (3, W) the inputs; ``gain_dt`` and ``decay`` (3, W) the lanes'
        adaptation constants; F (3, W) written. ``any_decay``: some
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

    # the fuzzy SMC's gain rows (its LaneLaw's gains): W is the switching gain, KD the
    # linear one; gain_dt = Gamma dt and decay = 1 - sigma Gamma dt for its adaptation
    FZ_LAM, FZ_W, FZ_KD, FZ_INV_PHI, FZ_GAIN_DT, FZ_DECAY = range(6)

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_state(W, ints, reals):
        """The fuzzy SMC's ``init``: scratch (5, 3, W); the consequents (W, E, 3, M); the
        filtered acceleration, the last velocity and F (3, 3, W); the estimator inputs
        (E, 3, W), rules (E, 3, W) and weights (E, 4, 3, W); a flag (some lane decays)."""
        n_est = max(ints[0], 1)
        n_rules = max(ints[1] * ints[2], 1)
        return (np.zeros((5, 3, W)), np.zeros((W, n_est, 3, n_rules)), np.zeros((3, 3, W)),
                np.zeros((n_est, 3, W)), np.zeros((n_est, 3, W)),
                np.zeros((n_est, 4, 3, W)), np.zeros(1, dtype=np.int64))

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_smc_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``FuzzyEstimatorSMC``: tau and s (3, W) of every lane.

        ``ints`` = (E, q sets, x sets, model_free, adapt, 0, the estimators' input codes),
        ``reals`` = (theta_max, the qdd low-pass gain, q_low, q_inv, rate, x_low (E),
        x_inv (E)); the state is :func:`fuzzy_state`'s, the gains rows ``FZ_*``."""
        scratch, th, fz_state, xin, rule, weight, flags = state
        W = qm.shape[1]
        if k == 0:  # some lane's decay is not 1 (x * 1.0 is x: the others may take it too)
            flags[0] = 0
            for j in range(3):
                for l in range(W):
                    if gains[FZ_DECAY, j, l] != 1.0:
                        flags[0] = 1
        qdr, qddr, model = scratch[2], scratch[3], scratch[4]
        qdd, qd_prev, F = fz_state[0], fz_state[1], fz_state[2]
        sliding_lanes(qm, vm, ref, gains[FZ_LAM], s, qdr, qddr)
        n_est = ints[0]
        if n_est > 0:
            if k > 0:  # the low-passed backward difference of the velocity
                for j in range(3):
                    for l in range(W):
                        raw = (vm[j, l] - qd_prev[j, l]) * reals[4]
                        qdd[j, l] = qdd[j, l] + reals[1] * (raw - qdd[j, l])
            for j in range(3):
                for l in range(W):
                    qd_prev[j, l] = vm[j, l]
            for m in range(n_est):
                code = ints[6 + m]
                source = vm if code == 0 else (qddr if code == 1 else qdd)
                for j in range(3):
                    for l in range(W):
                        xin[m, j, l] = source[j, l]
            bank_lanes(th, qm, xin, s, reals[2], reals[3], ints[1], reals[5:5 + n_est],
                       reals[5 + n_est:5 + 2 * n_est], ints[2], gains[FZ_GAIN_DT],
                       gains[FZ_DECAY], reals[0], ints[4] != 0, flags[0] != 0, F, rule,
                       weight)
        else:
            for j in range(3):
                for l in range(W):
                    F[j, l] = 0.0
        k_d, k_sw, inv_phi = gains[FZ_KD], gains[FZ_W], gains[FZ_INV_PHI]
        for j in range(3):
            for l in range(W):
                sj = s[j, l]
                sw = min(1.0, max(-1.0, sj * inv_phi[j, l]))
                tau[j, l] = F[j, l] - k_d[j, l] * sj - k_sw[j, l] * sw
        if not ints[3]:
            model_torque_lanes(out, qddr, qdr, vm, model)
            for j in range(3):
                for l in range(W):
                    tau[j, l] += model[j, l]

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_signals(state, gains, l, values):
        """The fuzzy SMC's ``record``: F and the consequents' norm per joint of lane l."""
        th, F = state[1], state[2][2]
        for j in range(3):
            values[0, j] = F[j, l]
            sq = 0.0
            for m in range(th.shape[1]):
                for r in range(th.shape[3]):
                    sq += th[l, m, j, r] * th[l, m, j, r]
            values[1, j] = np.sqrt(sq)
