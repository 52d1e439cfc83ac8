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
LAWS = {"smc": 0, "boundary_layer": 1, "pd_gravity": 2, "computed_torque": 3}
# The parameter arrays of every law, in the order law_step takes them (unused: 1).
PARAMETERS = ("lambda", "K", "A", "inv_phi", "Kp", "Kd")

if numba is not None:

    # inlined into the closed loop (numba IR level), as the laws were when the loop
    # spelled them out: no call and no array views per sample
    @njit(cache=True, error_model="numpy", inline="always")
    def law_step(law, qm, vm, rq, rqd, rqdd, k, r, lam, K, A, inv_phi, Kp, Kd, i,
                 mk, mj, mw, phi, out, buf3, tau, s):
        """tau (3,) and s (3,) of member ``i`` at sample ``k``, for law id ``law``.

        ``qm``, ``vm`` are the measured state; ``rq[k, r]``, ``rqd[k, r]``, ``rqdd[k, r]``
        the reference at this sample; the gains are rows ``i`` of (N, 3) arrays;
        ``mk, mj, mw`` the controller model's sparse coefficients; ``phi``, ``out``,
        ``buf3`` scratch. Indices, not row views, are passed: a view per argument and
        sample costs a measurable share of a 10 us run-step.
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
            terms(qm, mk, mj, mw, phi, out)
            for j in range(3):
                tau[j] = out[36 + j] - Kp[i, j] * e[j] - Kd[i, j] * ed[j]
                s[j] = ed[j] + (Kp[i, j] / Kd[i, j]) * e[j]
        else:  # computed torque (ComputedTorque)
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

    @njit(cache=True, error_model="numpy")
    def fuzzy_estimate(theta, q, x, s, q_low, q_inv, q_sets, x_low, x_inv, n_sets, gain_dt,
                       decay, theta_max, adapt, F):
        """The triangular fuzzy estimator bank of FuzzyEstimatorSMC, compiled.

        theta (N, E, 3, M) is updated in place; F (N, 3) receives the output. The
        arithmetic is that of ``FuzzyEstimatorSMC._estimate_sparse``.
        """
        n_runs, n_est = x.shape[0], x.shape[1]
        top = n_sets - 1   # x partitions: n_sets sets; rule (a, b) is a * n_sets + b
        q_top = q_sets - 1
        for i in range(n_runs):
            for j in range(3):
                u = min(max((q[i, j] - q_low) * q_inv, 0.0), q_top)
                iq = min(int(u), q_top - 1)
                tq = u - iq
                acc = 0.0
                for e in range(n_est):
                    v = min(max((x[i, e, j] - x_low[e]) * x_inv[e], 0.0), top)
                    ix = min(int(v), top - 1)
                    tx = v - ix
                    r = iq * n_sets + ix
                    w00 = (1.0 - tq) * (1.0 - tx)
                    w01 = (1.0 - tq) * tx
                    w10 = tq * (1.0 - tx)
                    w11 = tq * tx
                    th = theta[i, e, j]
                    acc += (th[r] * w00 + th[r + 1] * w01 + th[r + n_sets] * w10
                            + th[r + n_sets + 1] * w11)
                    if adapt:
                        if decay[i, j] != 1.0:
                            for m in range(th.shape[0]):
                                th[m] *= decay[i, j]
                        g = gain_dt[i, j] * s[i, j]
                        th[r] = min(max(th[r] - g * w00, -theta_max), theta_max)
                        th[r + 1] = min(max(th[r + 1] - g * w01, -theta_max), theta_max)
                        th[r + n_sets] = min(max(th[r + n_sets] - g * w10, -theta_max),
                                             theta_max)
                        th[r + n_sets + 1] = min(max(th[r + n_sets + 1] - g * w11,
                                                     -theta_max), theta_max)
                F[i, j] = acc
