"""The control laws that the compiled closed loop runs, and the fuzzy estimator bank.

Each law here is the compiled counterpart of a controller class's ``law``; a
class says which one it is through ``kernel_law()`` (see
:class:`pumactl.control.base.KernelLaw`), and tests hold every pair to 1e-12
rad. The model terms come from :mod:`pumactl.plant.compiled`.
"""

from __future__ import annotations

from pumactl.plant.compiled import christoffel_apply, numba, terms

if numba is not None:
    from numba import njit

# The compiled laws, by the name a controller's KernelLaw gives.
LAWS = {"smc": 0, "boundary_layer": 1, "pd_gravity": 2, "computed_torque": 3,
        "fuzzy_smc": 4}
# The parameter arrays of every law, in the order law_step takes them (unused: 1).
# The fuzzy SMC reads K as W, A as K_D (its tau has the boundary layer's shape),
# and gain_dt = Gamma dt, decay = 1 - sigma Gamma dt for its adaptation.
PARAMETERS = ("lambda", "K", "A", "inv_phi", "Kp", "Kd", "gain_dt", "decay")
# The estimators' second inputs, by code (FuzzyKernel.inputs)
ESTIMATOR_INPUTS = {"F1": 0, "F2": 1, "F3": 2}  # qd, qdd_r, the filtered qdd

if numba is not None:

    # inlined into the closed loop (numba IR level), as the laws were when the loop
    # spelled them out: no call and no array views per sample
    @njit(cache=True, error_model="numpy", inline="always")
    def law_step(law, qm, vm, rq, rqd, rqdd, k, r, lam, K, A, inv_phi, Kp, Kd, i,
                 mk, mj, mw, phi, out, buf3, tau, s, model_ready=False):
        """tau (3,) and s (3,) of member ``i`` at sample ``k``, for law id ``law``.

        ``qm``, ``vm`` are the measured state; ``rq[k, r]``, ``rqd[k, r]``, ``rqdd[k, r]``
        the reference at this sample; the gains are rows ``i`` of (N, 3) arrays;
        ``mk, mj, mw`` the controller model's sparse coefficients; ``phi``, ``out``,
        ``buf3`` scratch. Indices, not row views, are passed: a view per argument and
        sample costs a measurable share of a 10 us run-step. ``model_ready``: ``out``
        already holds the model's terms at ``qm`` (evaluated in lanes by the caller).
        """
        e = buf3[0]
        ed = buf3[1]
        for j in range(3):
            e[j] = qm[j] - rq[k, r, j]
            ed[j] = vm[j] - rqd[k, r, j]
        if law <= 1:  # smc, boundary layer (SlidingModeController, BoundaryLayerSMC)
            qdr = buf3[2]
            qddr = buf3[3]
            for j in range(3):
                s[j] = ed[j] + lam[i, j] * e[j]
                qdr[j] = rqd[k, r, j] - lam[i, j] * e[j]
                qddr[j] = rqdd[k, r, j] - lam[i, j] * ed[j]
            if not model_ready:
                terms(qm, mk, mj, mw, phi, out)
            cv = buf3[4]
            christoffel_apply(out, qdr, vm, cv)
            for j in range(3):
                if law == 0:
                    sw = 1.0 if s[j] > 0 else (-1.0 if s[j] < 0 else 0.0)
                else:
                    sw = min(1.0, max(-1.0, s[j] * inv_phi[i, j]))
                tau[j] = (out[3 * j] * qddr[0] + out[3 * j + 1] * qddr[1]
                          + out[3 * j + 2] * qddr[2] + cv[j] + out[36 + j]
                          - A[i, j] * s[j] - K[i, j] * sw)
        elif law == 2:  # pd plus gravity (PDGravity)
            if not model_ready:
                terms(qm, mk, mj, mw, phi, out)
            for j in range(3):
                tau[j] = out[36 + j] - Kp[i, j] * e[j] - Kd[i, j] * ed[j]
                s[j] = ed[j] + (Kp[i, j] / Kd[i, j]) * e[j]
        else:  # computed torque (ComputedTorque)
            if not model_ready:
                terms(qm, mk, mj, mw, phi, out)
            acc = buf3[2]
            cv = buf3[4]
            for j in range(3):
                acc[j] = rqdd[k, r, j] - Kd[i, j] * ed[j] - Kp[i, j] * e[j]
            christoffel_apply(out, vm, vm, cv)
            for j in range(3):
                tau[j] = (out[3 * j] * acc[0] + out[3 * j + 1] * acc[1]
                          + out[3 * j + 2] * acc[2] + cv[j] + out[36 + j])
                s[j] = ed[j] + (Kp[i, j] / Kd[i, j]) * e[j]

    @njit(cache=True, error_model="numpy", inline="always")
    def fuzzy_member(th, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gain_dt,
                     decay, theta_max, adapt, F):
        """One run's estimator bank: th (E, 3, M) updated in place, F (3,) written.

        ``q`` (3,), ``x`` (E, 3) and ``s`` (3,) are the run's inputs; ``gain_dt`` and
        ``decay`` its (3,) adaptation constants. The arithmetic is that of
        ``FuzzyEstimatorSMC._estimate_sparse``, rule by rule.
        """
        n_est = x.shape[0]
        top = n_sets - 1   # x partitions: n_sets sets; rule (a, b) is a * n_sets + b
        q_top = q_sets - 1
        for j in range(3):
            u = min(max((q[j] - q_low) * q_inv, 0.0), q_top)
            iq = min(int(u), q_top - 1)
            tq = u - iq
            acc = 0.0
            for e in range(n_est):
                v = min(max((x[e, j] - x_low[e]) * x_inv[e], 0.0), top)
                ix = min(int(v), top - 1)
                tx = v - ix
                r = iq * n_sets + ix
                w00 = (1.0 - tq) * (1.0 - tx)
                w01 = (1.0 - tq) * tx
                w10 = tq * (1.0 - tx)
                w11 = tq * tx
                th_ej = th[e, j]
                acc += (th_ej[r] * w00 + th_ej[r + 1] * w01 + th_ej[r + n_sets] * w10
                        + th_ej[r + n_sets + 1] * w11)
                if adapt:
                    if decay[j] != 1.0:
                        for m in range(th_ej.shape[0]):
                            th_ej[m] *= decay[j]
                    g = gain_dt[j] * s[j]
                    th_ej[r] = min(max(th_ej[r] - g * w00, -theta_max), theta_max)
                    th_ej[r + 1] = min(max(th_ej[r + 1] - g * w01, -theta_max), theta_max)
                    th_ej[r + n_sets] = min(max(th_ej[r + n_sets] - g * w10, -theta_max),
                                            theta_max)
                    th_ej[r + n_sets + 1] = min(max(th_ej[r + n_sets + 1] - g * w11,
                                                    -theta_max), theta_max)
            F[j] = acc

    @njit(cache=True, error_model="numpy")
    def fuzzy_estimate(theta, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gain_dt,
                       decay, theta_max, adapt, F):
        """The triangular fuzzy estimator bank of FuzzyEstimatorSMC for a batch:
        theta (N, E, 3, M) updated in place, F (N, 3) written (:func:`fuzzy_member`
        for every run)."""
        for i in range(x.shape[0]):
            fuzzy_member(theta[i], q[i], x[i], s[i], q_low, q_inv, q_sets, x_low, x_inv,
                         n_sets, gain_dt[i], decay[i], theta_max, adapt, F[i])

    @njit(cache=True, error_model="numpy", inline="always")
    def fuzzy_law_step(qm, vm, rq, rqd, rqdd, k, r, lam, K, A, inv_phi, gain_dt, decay, i,
                       mk, mj, mw, phi, out, buf3, fz_int, fz_real, fz_x, th, xin, fz_state,
                       tau, s, model_ready=False):
        """tau and s of the fuzzy-estimator SMC (``FuzzyEstimatorSMC.law``) for member ``i``.

        ``fz_int`` = (estimators E, q sets, x sets, model_free, adapt, has qd_prev, then
        the input code of each estimator); ``fz_real`` = (theta_max, accel_gain, q_low,
        1 / q spacing, rate); ``fz_x`` (2, E) the second inputs' universes (low,
        1 / spacing); ``model_ready`` as in :func:`law_step`. State, updated in place:
        ``th`` (E, 3, M) the consequents;
        ``fz_state`` (3, 3) rows the filtered acceleration, the last velocity
        (``fz_int[5]`` says whether it exists) and the output F. ``xin`` (E, 3) scratch.
        Under 30 arguments, so that CPython passes them one by one and numba can inline
        the call (a *args call it cannot).
        """
        # The sliding variables and the model torque are written out as in law_step:
        # shared inline helpers for both compiled to a 3-8 % slower loop (paired).
        qdd = fz_state[0]
        qd_prev = fz_state[1]
        F = fz_state[2]
        e = buf3[0]
        ed = buf3[1]
        qdr = buf3[2]
        qddr = buf3[3]
        for j in range(3):
            e[j] = qm[j] - rq[k, r, j]
            ed[j] = vm[j] - rqd[k, r, j]
        for j in range(3):
            s[j] = ed[j] + lam[i, j] * e[j]
            qdr[j] = rqd[k, r, j] - lam[i, j] * e[j]
            qddr[j] = rqdd[k, r, j] - lam[i, j] * ed[j]
        n_est = fz_int[0]
        if n_est > 0:
            if fz_int[5]:  # the low-passed backward difference of the velocity
                for j in range(3):
                    raw = (vm[j] - qd_prev[j]) * fz_real[4]
                    qdd[j] = qdd[j] + fz_real[1] * (raw - qdd[j])
            fz_int[5] = 1
            for j in range(3):
                qd_prev[j] = vm[j]
            for m in range(n_est):
                code = fz_int[6 + m]
                for j in range(3):
                    xin[m, j] = vm[j] if code == 0 else (qddr[j] if code == 1 else qdd[j])
            fuzzy_member(th, qm, xin, s, fz_real[2], fz_real[3], fz_int[1], fz_x[0], fz_x[1],
                         fz_int[2], gain_dt[i], decay[i], fz_real[0], fz_int[4] != 0, F)
        else:
            for j in range(3):
                F[j] = 0.0
        for j in range(3):
            sw = min(1.0, max(-1.0, s[j] * inv_phi[i, j]))
            tau[j] = F[j] - A[i, j] * s[j] - K[i, j] * sw
        if not fz_int[3]:
            if not model_ready:
                terms(qm, mk, mj, mw, phi, out)
            cv = buf3[4]
            christoffel_apply(out, qdr, vm, cv)
            for j in range(3):
                tau[j] += (out[3 * j] * qddr[0] + out[3 * j + 1] * qddr[1]
                           + out[3 * j + 2] * qddr[2] + cv[j] + out[36 + j])

    @njit(cache=True, error_model="numpy", inline="always")
    def tune_step(k, every, consts, qm, vm, rq, rqd, r, lam, lam_min, lam_max, i, edot_prev,
                  state):
        """One sample of ``LambdaTuner.update`` for member ``i``: every ``every`` samples,
        lam[i] <- clip(lam[i] alpha), alpha of eq. 105 (our reading of eq. 106, see
        :mod:`pumactl.control.tuning`). ``consts`` = (r_min, alpha_min, alpha_max, eps);
        ``edot_prev`` (3,) and ``state[0]`` (whether it exists) are the tuner's memory."""
        if k % every != 0:
            return
        if state[0]:
            for j in range(3):
                e = qm[j] - rq[k, r, j]
                ed = vm[j] - rqd[k, r, j]
                r_v = abs(ed) / max(abs(edot_prev[j]), consts[3])
                alpha = e**2 - (r_v - consts[0]) ** 2 / (1 + abs(e)) + consts[0]
                alpha = min(max(alpha, consts[1]), consts[2])
                lam[i, j] = min(max(lam[i, j] * alpha, lam_min[i, j]), lam_max[i, j])
        for j in range(3):
            edot_prev[j] = vm[j] - rqd[k, r, j]
        state[0] = 1
