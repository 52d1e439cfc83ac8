"""MIMO adaptive fuzzy-estimator SMC (paper eqs. 91 to 95), with and without a model.

    tau = [M^ qdd_r + C^(q, qd) qd_r + G^] + F - K_D s - W sat(s / phi)      (94)
    F = F1(q, qd) + F2(q, qdd_r) + F3(q, qdd)                                (91-93, 97)
    theta_j^e <- theta_j^e + dt (-Gamma_j s_j eps^e - sigma Gamma_j theta_j^e)   (95)

The bracket is dropped in the model-free variant. Each estimator F^e is, per
joint j, a two-input fuzzy system on (q_j, x^e_j) with a grid rule base (our
reading of "we divide the fuzzy system into three parts" to keep the rule base
small): n_q x n_x rules per estimator and joint.

Signs (derived in docs/model.md so that V = 1/2 s^T M s + sum 1/(2 Gamma)
phi^T phi decreases): F estimates Delta F = (M q_r'' + C q_r' + G) - (model
part), the torque the model misses, and enters with +; the adaptation is
theta' = -Gamma s eps. sigma-modification (sigma >= 0, 1/s) and a box
|theta| <= theta_max keep theta bounded under noise.

qdd is not measured: it is a first-order low-pass (cutoff ``accel_cutoff``, Hz)
of the backward difference of the velocity the controller uses.
"""

from __future__ import annotations

import numpy as np

from pumactl.control import compiled as compiled_laws
from pumactl.control.base import (
    ControlOutput,
    KernelLaw,
    SampledController,
    per_joint,
    sliding_reference,
)
from pumactl.control.fuzzy import Partition, active_sets, evaluate, firing_strengths
from pumactl.control.lane_laws import FUZZY_SMC_LANES
from pumactl.control.tuning import LambdaTuner
from pumactl.plant.compiled import kernel_array

ESTIMATORS = ("F1", "F2", "F3")  # inputs (q, qd), (q, qdd_r), (q, qdd)
_SLOPE = np.array([-1.0, 1.0])   # (1 - t, t) = t * _SLOPE + _OFFSET
_OFFSET = np.array([1.0, 0.0])


class FuzzyEstimatorSMC(SampledController):
    """Adaptive fuzzy-estimator sliding-mode control.

    Parameters
    ----------
    lambda_, KD, W, phi : array_like, (3,) or (N, 3)
        Sliding slope (1/s), linear gain (N m s/rad), switching gain (N m),
        boundary layer (rad/s).
    Gamma : array_like
        Adaptation gain per joint (N m per (rad/s) per s), shared by the estimators.
    sigma : float
        sigma-modification rate (1/s); 0 turns it off.
    theta_max : float
        Bound on every consequent |theta| (N m).
    partitions : dict
        ``{"q": Partition, "F1": Partition, "F2": Partition, "F3": Partition}``:
        the fuzzy sets of q and of each estimator's second input (the second
        inputs share one set count, so the estimators run as one array bank).
    estimators : sequence of str
        Which of F1, F2, F3 are used.
    accel_cutoff : float
        Low-pass cutoff of the qdd estimate (Hz).
    model_free : bool
        Drop M^ qdd_r + C^ qd_r + G^.
    adapt : bool
        False freezes theta at zero (for comparisons).
    tuner : LambdaTuner, optional
    **base
        ``model``, ``rate``, ``velocity``.
    """

    def __init__(self, *, lambda_, KD, W, phi, Gamma, sigma: float, theta_max: float,
                 partitions: dict[str, Partition], estimators=ESTIMATORS,
                 accel_cutoff: float = 20.0, model_free: bool = False, adapt: bool = True,
                 tuner: LambdaTuner | None = None, **base) -> None:
        super().__init__(**base)
        self.lambda_ = per_joint(lambda_, "lambda", self.model.n)
        self.KD = per_joint(KD, "KD", self.model.n)
        self.W = per_joint(W, "W", self.model.n)
        self._inv_phi = 1.0 / per_joint(phi, "phi", self.model.n)
        self.Gamma = per_joint(Gamma, "Gamma", self.model.n)
        self.sigma, self.theta_max = float(sigma), float(theta_max)
        self.partitions = partitions
        self.estimators = tuple(estimators)
        unknown = set(self.estimators) - set(ESTIMATORS)
        if unknown:
            raise ValueError(f"unknown estimators {sorted(unknown)}; use {ESTIMATORS}")
        self.model_free, self.adapt, self.tuner = model_free, adapt, tuner
        self.compiled = True  # use the numba estimator where available (False: numpy)
        self._dt = 1.0 / self.rate
        self._accel_gain = 1.0 - np.exp(-2 * np.pi * accel_cutoff * self._dt)
        self.theta: dict[str, np.ndarray] = {}
        self._last: dict[str, np.ndarray] = {}

    def kernel_law(self) -> KernelLaw | None:
        """The compiled law: triangular sets (the sparse bank), this class's law and
        estimator, and the compiled estimator not switched off."""
        parts = [self.partitions[e] for e in self.estimators]
        pq = self.partitions["q"]
        if (not self.compiled or not self._tuner_compiles()
                or any(p.shape != "triangular" for p in [pq, *parts])
                or len({p.n for p in parts}) > 1
                or not self._same_law_as(FuzzyEstimatorSMC, "law", "step", "estimate",
                                         "_estimator_term", "_acceleration", "reset")):
            return None
        if FUZZY_SMC_LANES is None:  # no numba
            return None
        gain_dt = self.Gamma * self._dt
        params = {"lambda": self.lambda_, "W": self.W, "KD": self.KD, "inv_phi": self._inv_phi,
                  "gain_dt": gain_dt, "decay": 1.0 - self.sigma * gain_dt}
        # the constants fuzzy_smc_step reads (pumactl.control.lanes)
        ints = [len(parts), pq.n, parts[0].n if parts else 2, self.model_free, self.adapt, 0,
                *(compiled_laws.ESTIMATOR_INPUTS[e] for e in self.estimators)]
        reals = [self.theta_max, float(self._accel_gain), float(pq.low),
                 1.0 / float(pq.spacing), self.rate,
                 *(float(p.low) for p in parts), *(1.0 / float(p.spacing) for p in parts)]
        return KernelLaw(FUZZY_SMC_LANES, params, tuner=self.tuner, ints=ints, reals=reals,
                         model=not self.model_free)

    def rules_per_joint(self) -> dict[str, int]:
        """Rule count of each estimator for one joint (n_q x n_x)."""
        nq = self.partitions["q"].n
        return {e: nq * self.partitions[e].n for e in self.estimators}

    def reset(self, n: int) -> None:
        super().reset(n)
        self._qd_prev: np.ndarray | None = None
        self._qdd = np.zeros((n, self.model.n))
        if self.tuner is not None:
            self.tuner.reset(n)
        if not self.estimators:  # the SMC-only law: F = 0
            self.theta = np.zeros((n, 0, self.model.n, 0))
            return
        parts = [self.partitions[e] for e in self.estimators]
        if len({p.n for p in parts}) != 1 or len({p.shape for p in parts}) != 1:
            raise ValueError("the estimators' second inputs must share set count and shape")
        # One bank: axis 1 is the estimator, with its own universe for the second input.
        self._second = Partition(np.array([p.low for p in parts])[:, None],
                                 np.array([p.high for p in parts])[:, None], parts[0].n,
                                 parts[0].shape)
        rules = self.partitions["q"].n * parts[0].n
        self.theta = np.zeros((n, len(parts), self.model.n, rules))  # (N, estimator, joint, rule)
        # With triangular sets only 4 rules fire: index them in the flat theta.
        self._sparse = self.partitions["q"].shape == "triangular" == parts[0].shape
        joints = self.model.n
        self._base = (np.arange(n * len(parts) * joints) * rules).reshape(n, len(parts), joints)
        nx = parts[0].n
        self._nx = nx
        self._corner_offsets = np.array([0, 1, nx, nx + 1])  # (a, b) (a, b+1) (a+1, b) ...
        pq = self.partitions["q"]
        self._q_grid = (float(pq.low), 1.0 / float(pq.spacing), pq.n)
        self._x_grid = (self._second.low, 1.0 / np.asarray(self._second.spacing), nx)
        self._gain_dt = self.Gamma * self._dt
        self._sigma_decay = 1.0 - self.sigma * self._gain_dt[..., None, :, None]
        self._gain_dt_n = np.ascontiguousarray(np.broadcast_to(self._gain_dt,
                                                               (n, self.model.n)))
        self._decay_n = 1.0 - self.sigma * self._gain_dt_n
        # the compiled estimator's grid columns, contiguous once here, not at every step
        self._x_low = kernel_array(self._x_grid[0][:, 0])
        self._x_inv = kernel_array(self._x_grid[1][:, 0])

    def _acceleration(self, qd: np.ndarray) -> np.ndarray:
        if self._qd_prev is not None:
            raw = (qd - self._qd_prev) * self.rate
            self._qdd = self._qdd + self._accel_gain * (raw - self._qdd)
        self._qd_prev = qd.copy()
        return self._qdd

    def law(self, q, qd, e, edot, qd_d, qdd_d) -> ControlOutput:
        lam = self.lambda_ if self.tuner is None else self.tuner.update(e, edot)
        s, qd_r, qdd_r = sliding_reference(lam, e, edot, qd_d, qdd_d)
        if not self.estimators:
            F = np.zeros_like(s)
        else:
            F = self._estimator_term(q, qd, qdd_r, s)
        tau = F - self.KD * s - self.W * np.clip(s * self._inv_phi, -1.0, 1.0)
        if not self.model_free:
            tau += self.model.model_torque(q, qd, qd_r, qdd_r)
        self._last = {"F": F, "lambda": lam}
        return ControlOutput(tau, s)

    def _estimator_term(self, q, qd, qdd_r, s):
        second = {"F1": qd, "F2": qdd_r, "F3": self._acceleration(qd)}
        x = np.stack([second[name] for name in self.estimators], axis=1)  # (N, E, 3)
        return self.estimate(q, x, s)

    def estimate(self, q: np.ndarray, x: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The fuzzy estimator F (N, 3) for q (N, 3) and second inputs x (N, E, 3),
        then one adaptation step with the sliding variable s (N, 3).

        The adaptation is one explicit-Euler step of eq. 95 (sign as derived),
        with sigma-modification and the |theta| <= theta_max box.
        """
        if self._sparse and self.compiled and compiled_laws.numba is not None:
            F = np.empty_like(s)
            a = kernel_array  # one argument type, one compilation
            compiled_laws.fuzzy_estimate(
                self.theta, a(q), a(x), a(s), *self._q_grid, self._x_low, self._x_inv,
                self._nx, self._gain_dt_n, self._decay_n, self.theta_max, self.adapt, F)
            return F
        if self._sparse:
            return self._estimate_sparse(q, x, s)
        eps = firing_strengths((self.partitions["q"], self._second), q[:, None, :], x)
        F = evaluate(self.theta, eps).sum(axis=1)
        if self.adapt:
            gain = (self.Gamma * self._dt)[..., None, :, None]  # (N or 1, 1, 3, 1)
            self.theta -= gain * (s[:, None, :, None] * eps + self.sigma * self.theta)
            np.clip(self.theta, -self.theta_max, self.theta_max, out=self.theta)
        return F

    def _estimate_sparse(self, q: np.ndarray, x: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Triangular partitions: only 2 x 2 rules fire per system, so F and the
        adaptation touch 4 consequents of each (the same arithmetic as the dense
        form, whose other firing strengths are exactly 0). Written with plain
        ufuncs: at 3 joints, numpy's per-call overhead is the cost."""
        iq, tq = active_sets(q, *self._q_grid)                   # (N, 3)
        ix, tx = active_sets(x, *self._x_grid)                   # (N, E, 3)
        flat = (self._base + iq[:, None, :] * self._nx + ix)[..., None] + self._corner_offsets
        wq = tq[..., None] * _SLOPE + _OFFSET                 # (N, 3, 2): 1 - t, t
        wx = tx[..., None] * _SLOPE + _OFFSET                 # (N, E, 3, 2)
        w = (wq[:, None, :, :, None] * wx[..., None, :]).reshape(flat.shape)  # (N, E, 3, 4)
        theta = self.theta.reshape(-1)
        active = theta[flat]
        F = (active * w).sum(axis=(1, 3))
        if self.adapt:
            if self.sigma:
                self.theta *= self._sigma_decay
                active = theta[flat]
            step = (self._gain_dt * s)[:, None, :, None] * w
            theta[flat] = np.minimum(np.maximum(active - step, -self.theta_max), self.theta_max)
        return F

    def theta_norm(self) -> np.ndarray:
        """|theta| per run and joint over all estimators and rules (N m), (N, 3)."""
        return np.sqrt(np.sum(self.theta**2, axis=(1, 3)))

    def signals(self) -> dict[str, np.ndarray]:
        out = {"F": self._last["F"], "theta_norm": self.theta_norm()}
        if self.tuner is not None:
            out["lambda"] = self._last["lambda"]
        return out
