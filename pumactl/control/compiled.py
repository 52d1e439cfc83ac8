"""What the compiled laws share besides their lanes: the fuzzy estimator bank run by run,
and the lambda tuner's step.

The compiled closed loop runs its laws in SIMD lanes (:mod:`pumactl.control.lanes`);
each is the compiled counterpart of a controller class's ``law``, a value
(:class:`pumactl.control.lane_law.LaneLaw`) that the class gives through
``kernel_law()``.
Tests hold every pair to 1e-12 rad. Here stay the scalar pieces other loops use: the
estimator bank for a batch (:func:`fuzzy_estimate`, the numpy loop's) and the tuner's
step (:func:`lambda_tuning_step`, the FPGA plugin's loop).
"""

from __future__ import annotations

from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

# The estimators' second inputs, by the code fuzzy_smc_step reads (its ints[6:])
ESTIMATOR_INPUTS = {"F1": 0, "F2": 1, "F3": 2}  # qd, qdd_r, the filtered qdd

if numba is not None:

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
        for j in range(q.shape[0]):  # the joints (3 for the paper's arm)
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
    def lambda_tuning_step(k, every, consts, qm, vm, rq, rqd, r, lam, lam_min, lam_max, i,
                           edot_prev, state):
        """One sample of ``LambdaTuner.update`` for member ``i``: every ``every`` samples,
        lam[i] <- clip(lam[i] alpha), alpha of eq. 105 (our reading of eq. 106, see
        :mod:`pumactl.control.tuning`). ``consts`` = (r_min, alpha_min, alpha_max, eps);
        ``edot_prev`` (3,) and ``state[0]`` (whether it exists) are the tuner's memory."""
        if k % every != 0:
            return
        if state[0]:
            for j in range(qm.shape[0]):
                e = qm[j] - rq[k, r, j]
                ed = vm[j] - rqd[k, r, j]
                r_v = abs(ed) / max(abs(edot_prev[j]), consts[3])
                alpha = e**2 - (r_v - consts[0]) ** 2 / (1 + abs(e)) + consts[0]
                alpha = min(max(alpha, consts[1]), consts[2])
                lam[i, j] = min(max(lam[i, j] * alpha, lam_min[i, j]), lam_max[i, j])
        for j in range(qm.shape[0]):
            edot_prev[j] = vm[j] - rqd[k, r, j]
        state[0] = 1
