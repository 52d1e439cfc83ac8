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

    # the fuzzy SMC's gain rows (its LaneLaw's gains): W is the switching gain, KD the
    # linear one; gain_dt = Gamma dt and decay = 1 - sigma Gamma dt for its adaptation
    FZ_LAM, FZ_W, FZ_KD, FZ_INV_PHI, FZ_GAIN_DT, FZ_DECAY = range(6)
    # the rows of its state's (6 + 6 E, 3, W) array: the reference velocity and
    # acceleration, the model torque, the filtered acceleration, the last velocity, the
    # estimate F, then the E estimators' second inputs, their first rules' indices (a
    # float, exact) and their four rule weights each. One array, not seven and a dozen
    # row views of them: numba counts a reference to every array a call receives, in and
    # out, and in a block of one that counting was two fifths of the law's time.
    ROW_QDR, ROW_QDDR, ROW_MODEL, ROW_QDD, ROW_QD_PREV, ROW_F, ROW_X = range(7)

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def bank_lanes(th, q, f, s, reals, ints, gains, any_decay):
        """The fuzzy estimator bank of every lane, as
        :func:`~pumactl.control.compiled.fuzzy_member` run by run.

        ``th`` the consequents, flat: the consequent m of lane l, estimator e, joint j at
        ``((l E + e) 3 + j) M + m``, updated in place. ``q`` (3, W) and ``s`` (3, W) the
        inputs; ``f`` the state rows (``ROW_*``): reads the estimators' inputs, writes F,
        and the rules and weights as scratch. ``reals``, ``ints`` and ``gains`` as
        :func:`fuzzy_smc_step` reads them. ``any_decay``: some lane's decay is not 1
        (x * 1.0 is x, so the lanes whose decay is 1 may be multiplied too).

        The phases keep the scalar order where it matters: the rule (e, j) is read
        before it decays and adapts, no rule reads another's consequents, and each
        lane's estimate sums its estimators in order.
        """
        W = q.shape[1]
        n_est = ints[0]
        rule, weight = ROW_X + n_est, ROW_X + 2 * n_est  # the first row of each
        q_low, q_inv, q_sets, n_sets, theta_max = reals[2], reals[3], ints[1], ints[2], reals[0]
        M = q_sets * n_sets
        top = n_sets - 1
        q_top = q_sets - 1
        for j in range(3):  # the memberships, in vector loops (floor, not int(): AVX2 has
            for e in range(n_est):  # no vector conversion to int64; the same values)
                x_low, x_inv = reals[5 + e], reals[5 + n_est + e]
                for l in range(W):
                    u = min(max((q[j, l] - q_low) * q_inv, 0.0), q_top)
                    iq = min(np.floor(u), q_top - 1)
                    tq = u - iq
                    v = min(max((f[ROW_X + e, j, l] - x_low) * x_inv, 0.0), top)
                    ix = min(np.floor(v), top - 1)
                    tx = v - ix
                    f[rule + e, j, l] = iq * n_sets + ix
                    f[weight + 4 * e, j, l] = (1.0 - tq) * (1.0 - tx)
                    f[weight + 4 * e + 1, j, l] = (1.0 - tq) * tx
                    f[weight + 4 * e + 2, j, l] = tq * (1.0 - tx)
                    f[weight + 4 * e + 3, j, l] = tq * tx
        for j in range(3):  # the estimate: four gathers per lane and estimator
            for l in range(W):
                f[ROW_F, j, l] = 0.0
            for e in range(n_est):
                w = weight + 4 * e
                for l in range(W):
                    at = ((l * n_est + e) * 3 + j) * M + np.int64(f[rule + e, j, l])
                    f[ROW_F, j, l] += (th[at] * f[w, j, l] + th[at + 1] * f[w + 1, j, l]
                                       + th[at + n_sets] * f[w + 2, j, l]
                                       + th[at + n_sets + 1] * f[w + 3, j, l])
        if ints[4] == 0:  # no adaptation
            return
        if any_decay:
            for l in range(W):
                for e in range(n_est):
                    for j in range(3):
                        d = gains[FZ_DECAY, j, l]
                        at = ((l * n_est + e) * 3 + j) * M
                        for m in range(M):
                            th[at + m] *= d
        for e in range(n_est):  # the adaptation: four scatters per lane and estimator
            for j in range(3):
                for l in range(W):
                    g = gains[FZ_GAIN_DT, j, l] * s[j, l]
                    at = ((l * n_est + e) * 3 + j) * M + np.int64(f[rule + e, j, l])
                    for c in range(4):
                        m = at + (c >> 1) * n_sets + (c & 1)
                        th[m] = min(max(th[m] - g * f[weight + 4 * e + c, j, l], -theta_max),
                                    theta_max)

    @njit(cache=True, nogil=True, error_model="numpy", inline="always")
    def bank_one(th, q, f, s, reals, ints, gains, any_decay):
        """:func:`bank_lanes` for a block of one lane, estimator by estimator as
        :func:`~pumactl.control.compiled.fuzzy_member`: the same operations on the same
        values (each rule's consequents are read, decayed and adapted before the next
        rule's, which no other rule reads), so the same bits, without the lane loops'
        set-up, which a lane of one pays at every one of its 13 loops."""
        n_est = ints[0]
        q_low, q_inv, q_sets, n_sets, theta_max = reals[2], reals[3], ints[1], ints[2], reals[0]
        M = q_sets * n_sets
        top = n_sets - 1
        q_top = q_sets - 1
        adapt = ints[4] != 0
        for j in range(3):
            u = min(max((q[j, 0] - q_low) * q_inv, 0.0), q_top)
            iq = min(np.floor(u), q_top - 1)
            tq = u - iq
            d = gains[FZ_DECAY, j, 0]
            g = gains[FZ_GAIN_DT, j, 0] * s[j, 0]
            acc = 0.0
            for e in range(n_est):
                v = min(max((f[ROW_X + e, j, 0] - reals[5 + e]) * reals[5 + n_est + e], 0.0),
                        top)
                ix = min(np.floor(v), top - 1)
                tx = v - ix
                w0 = (1.0 - tq) * (1.0 - tx)
                w1 = (1.0 - tq) * tx
                w2 = tq * (1.0 - tx)
                w3 = tq * tx
                base = (e * 3 + j) * M
                at = base + np.int64(iq * n_sets + ix)
                acc += (th[at] * w0 + th[at + 1] * w1 + th[at + n_sets] * w2
                        + th[at + n_sets + 1] * w3)
                if adapt:
                    if any_decay:
                        for m in range(M):
                            th[base + m] *= d
                    th[at] = min(max(th[at] - g * w0, -theta_max), theta_max)
                    th[at + 1] = min(max(th[at + 1] - g * w1, -theta_max), theta_max)
                    th[at + n_sets] = min(max(th[at + n_sets] - g * w2, -theta_max),
                                          theta_max)
                    th[at + n_sets + 1] = min(max(th[at + n_sets + 1] - g * w3, -theta_max),
                                              theta_max)
            f[ROW_F, j, 0] = acc

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_state(W, ints, reals):
        """The fuzzy SMC's ``init``: the state rows (6 + 6 E, 3, W) (``ROW_*``), the
        consequents flat (W E 3 M,) and a flag (some lane decays)."""
        n_est = max(ints[0], 1)
        n_rules = max(ints[1] * ints[2], 1)
        return (np.zeros((ROW_X + 6 * n_est, 3, W)), np.zeros(W * n_est * 3 * n_rules),
                np.zeros(1, dtype=np.int64))

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_smc_step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s):
        """The lane law of ``FuzzyEstimatorSMC``: tau and s (3, W) of every lane.

        ``ints`` = (E, q sets, x sets, model_free, adapt, 0, the estimators' input codes),
        ``reals`` = (theta_max, the qdd low-pass gain, q_low, q_inv, rate, x_low (E),
        x_inv (E)); the state is :func:`fuzzy_state`'s, the gains rows ``FZ_*``. Reads its
        arrays by index, never through a row view (a view is one more counted reference).
        """
        f, th, flags = state
        W = qm.shape[1]
        if k == 0:  # some lane's decay is not 1 (x * 1.0 is x: the others may take it too)
            flags[0] = 0
            for j in range(3):
                for l in range(W):
                    if gains[FZ_DECAY, j, l] != 1.0:
                        flags[0] = 1
        for j in range(3):  # sliding_lanes' arithmetic, lambda read in place
            for l in range(W):
                lam = gains[FZ_LAM, j, l]
                ej = qm[j, l] - ref[REF_Q, j, l]
                edj = vm[j, l] - ref[REF_QD, j, l]
                s[j, l] = edj + lam * ej
                f[ROW_QDR, j, l] = ref[REF_QD, j, l] - lam * ej
                f[ROW_QDDR, j, l] = ref[REF_QDD, j, l] - lam * edj
        n_est = ints[0]
        if n_est > 0:
            if k > 0:  # the low-passed backward difference of the velocity
                for j in range(3):
                    for l in range(W):
                        raw = (vm[j, l] - f[ROW_QD_PREV, j, l]) * reals[4]
                        f[ROW_QDD, j, l] = f[ROW_QDD, j, l] + reals[1] * (raw
                                                                          - f[ROW_QDD, j, l])
            for j in range(3):
                for l in range(W):
                    f[ROW_QD_PREV, j, l] = vm[j, l]
            for m in range(n_est):
                code = ints[6 + m]
                source = ROW_QDDR if code == 1 else ROW_QDD
                for j in range(3):
                    for l in range(W):
                        f[ROW_X + m, j, l] = vm[j, l] if code == 0 else f[source, j, l]
            if W == 1:
                bank_one(th, qm, f, s, reals, ints, gains, flags[0] != 0)
            else:
                bank_lanes(th, qm, f, s, reals, ints, gains, flags[0] != 0)
        else:
            for j in range(3):
                for l in range(W):
                    f[ROW_F, j, l] = 0.0
        for j in range(3):
            for l in range(W):
                sj = s[j, l]
                sw = min(1.0, max(-1.0, sj * gains[FZ_INV_PHI, j, l]))
                tau[j, l] = (f[ROW_F, j, l] - gains[FZ_KD, j, l] * sj
                             - gains[FZ_W, j, l] * sw)
        if not ints[3]:
            model_torque_lanes(out, f[ROW_QDDR], f[ROW_QDR], vm, f[ROW_MODEL])
            for j in range(3):
                for l in range(W):
                    tau[j, l] += f[ROW_MODEL, j, l]

    @njit(cache=True, nogil=True, error_model="numpy")
    def fuzzy_signals(state, gains, l, values):
        """The fuzzy SMC's ``record``: F and the consequents' norm per joint of lane l."""
        f, th = state[0], state[1]
        n_est = (f.shape[0] - ROW_X) // 6
        M = th.shape[0] // (f.shape[2] * n_est * 3)
        for j in range(3):
            values[0, j] = f[ROW_F, j, l]
            sq = 0.0
            for m in range(n_est):
                at = ((l * n_est + m) * 3 + j) * M
                for r in range(M):
                    sq += th[at + r] * th[at + r]
            values[1, j] = np.sqrt(sq)
