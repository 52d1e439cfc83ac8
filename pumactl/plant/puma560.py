"""The 3-DOF PUMA 560 (joints 1 to 3, wrist locked): explicit AKB dynamic model.

Equation of motion (``shared/reference/puma560-akb.md``)::

    tau = M(q) qdd + B(q)[qd1 qd2, qd1 qd3, qd2 qd3] + C(q)[qd1^2, qd2^2, qd3^2] + G(q)
          (+ friction, when enabled)

Every coefficient of M, B, C and G is linear in the constants and in a small
set of trigonometric basis functions of (q2, q3). The model is therefore
evaluated as one matrix product ``phi(q) @ W(params)``: ``phi`` holds the
basis functions, ``W`` (built once per parameter set) holds the constants.
The product gives M, the Christoffel symbols Gamma_ijk of M and G together,
so one trig evaluation and one BLAS call serve a batch of any size.

The Coriolis matrix is the Christoffel one, ``C_ij = sum_k Gamma_ijk qd_k``,
for which ``Mdot - 2 C`` is skew-symmetric (the property the SMC Lyapunov
proofs use). ``C(q, qd) qd`` equals the vector ``B[qd qd] + C[qd^2]``.

Shapes: joint vectors are ``(..., 3)``; a single state ``(3,)`` gives results
without a batch axis. SI units: rad, rad/s, N m, kg m^2, J.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pumactl.plant.params import Puma560Params, index_of

# --- trigonometric basis -------------------------------------------------------------
# Angles whose sine and cosine appear in the model: q2, q3, q2 + q3, 2 q2 + q3.
_ANGLES = np.array([[0, 0, 0, 0], [1, 0, 1, 2], [0, 1, 1, 1]], dtype=float)  # q @ _ANGLES
_TRIG = ("1", "s2", "s3", "s23", "S223", "c2", "c3", "c23", "C223")
_PRODUCTS = (("c2", "c2"), ("s2", "s2"), ("s23", "s23"), ("s23", "c23"),
             ("s2", "c2"), ("c2", "s23"), ("c2", "c23"))
BASIS: tuple[str, ...] = _TRIG + tuple(a + b for a, b in _PRODUCTS)
_B = {name: i for i, name in enumerate(BASIS)}
_PROD_LEFT = np.array([_TRIG.index(a) for a, _ in _PRODUCTS])
_PROD_RIGHT = np.array([_TRIG.index(b) for _, b in _PRODUCTS])

# --- named model coefficients (the reference's M_ij, b_ijk, c_ij, G_i) -----------------
_NAMED = ("M11", "M12", "M13", "M22", "M23", "M33",
          "b112", "b113", "b123", "b223", "c12", "G2", "G3")
_Q = {name: i for i, name in enumerate(_NAMED)}


def _named_to_outputs() -> np.ndarray:
    """Fixed linear map from the named coefficients to [M (9), Gamma (27), G (3)].

    Gamma_ijk = b_i{jk} / 2 for j != k and Gamma_ijj = c_ij; the centrifugal
    coefficients other than c12 follow from the b's (reference, "Centrifugal
    coefficients"). Indices below are zero-based (joint 1 -> 0).
    """
    L = np.zeros((len(_NAMED), 39))
    sym = {(0, 0): "M11", (0, 1): "M12", (0, 2): "M13",
           (1, 1): "M22", (1, 2): "M23", (2, 2): "M33"}
    for (i, j), name in sym.items():
        L[_Q[name], 3 * i + j] = 1.0
        L[_Q[name], 3 * j + i] = 1.0

    def gamma(i: int, j: int, k: int, name: str, factor: float) -> None:
        L[_Q[name], 9 + 9 * i + 3 * j + k] += factor
        if j != k:
            L[_Q[name], 9 + 9 * i + 3 * k + j] += factor

    gamma(0, 0, 1, "b112", 0.5)
    gamma(0, 0, 2, "b113", 0.5)
    gamma(0, 1, 2, "b123", 0.5)
    gamma(0, 1, 1, "c12", 1.0)
    gamma(0, 2, 2, "b123", 0.5)   # c13 = b123 / 2
    gamma(1, 0, 0, "b112", -0.5)  # c21 = -b112 / 2
    gamma(1, 1, 2, "b223", 0.5)
    gamma(1, 2, 2, "b223", 0.5)   # c23 = b223 / 2
    gamma(2, 0, 0, "b113", -0.5)  # c31 = -b113 / 2
    gamma(2, 1, 1, "b223", -0.5)  # c32 = -b223 / 2
    L[_Q["G2"], 36 + 1] = 1.0
    L[_Q["G3"], 36 + 2] = 1.0
    return L


_NAMED_TO_OUTPUTS = _named_to_outputs()


def coefficient_matrix(params: Puma560Params) -> np.ndarray:
    """Weights W such that ``basis(q) @ W = [M (9), Gamma (27), G (3)]``.

    Each ``put`` line is one term of the reference formulas.

    Returns
    -------
    ndarray, shape (K, 39) or (N, K, 39)
        K = ``len(BASIS)``.
    """
    p = params.values

    def c(name: str) -> np.ndarray:
        return p[..., index_of(name)]

    W = np.zeros(p.shape[:-1] + (len(BASIS), len(_NAMED)))

    def put(quantity: str, basis: str, value: np.ndarray) -> None:
        W[..., _B[basis], _Q[quantity]] += value

    I1, I2, I3, I4, I5, I6, I7, I8, I9, I10, I11, I12, I13 = (
        c(f"I{i}") for i in range(1, 14))
    I15, I16, I18, I22 = c("I15"), c("I16"), c("I18"), c("I22")
    Im1, Im2, Im3 = c("Im1"), c("Im2"), c("Im3")
    g1, g2, g3, g4, g5 = (c(f"g{i}") for i in range(1, 6))

    # M11 = Im1 + I1 + I3 c2^2 + I7 s23^2 + I10 s23 c23 + I11 s2 c2
    #       + 2 [I5 c2 s23 + I12 c2 c23 + I15 s23^2 + I16 c2 s23 + I22 s23 c23]
    put("M11", "1", Im1 + I1)
    put("M11", "c2c2", I3)
    put("M11", "s23s23", I7 + 2 * I15)
    put("M11", "s23c23", I10 + 2 * I22)
    put("M11", "s2c2", I11)
    put("M11", "c2s23", 2 * (I5 + I16))
    put("M11", "c2c23", 2 * I12)
    # M12 = I4 s2 + I8 c23 + I9 c2 + I13 s23 - I18 c23
    put("M12", "s2", I4)
    put("M12", "c23", I8 - I18)
    put("M12", "c2", I9)
    put("M12", "s23", I13)
    # M13 = I8 c23 + I13 s23 - I18 c23
    put("M13", "c23", I8 - I18)
    put("M13", "s23", I13)
    # M22 = Im2 + I2 + I6 + 2 [I5 s3 + I12 c3 + I15 + I16 s3]
    put("M22", "1", Im2 + I2 + I6 + 2 * I15)
    put("M22", "s3", 2 * (I5 + I16))
    put("M22", "c3", 2 * I12)
    # M23 = I5 s3 + I6 + I12 c3 + I16 s3 + 2 I15
    put("M23", "1", I6 + 2 * I15)
    put("M23", "s3", I5 + I16)
    put("M23", "c3", I12)
    # M33 = Im3 + I6 + 2 I15
    put("M33", "1", Im3 + I6 + 2 * I15)
    # b112 = 2 [-I3 s2 c2 + I5 C223 + I7 s23 c23 - I12 S223 + 2 I15 s23 c23 + I16 C223
    #           + I22 (1 - 2 s23^2)] + I10 (1 - 2 s23^2) + I11 (1 - 2 s2^2)
    put("b112", "s2c2", -2 * I3)
    put("b112", "C223", 2 * (I5 + I16))
    put("b112", "s23c23", 2 * I7 + 4 * I15)
    put("b112", "S223", -2 * I12)
    put("b112", "1", 2 * I22 + I10 + I11)
    put("b112", "s23s23", -2 * (2 * I22 + I10))
    put("b112", "s2s2", -2 * I11)
    # b113 = 2 [I5 c2 c23 + I7 s23 c23 - I12 c2 s23 + 2 I15 s23 c23 + I16 c2 c23
    #           + I22 (1 - 2 s23^2)] + I10 (1 - 2 s23^2)
    put("b113", "c2c23", 2 * (I5 + I16))
    put("b113", "s23c23", 2 * I7 + 4 * I15)
    put("b113", "c2s23", -2 * I12)
    put("b113", "1", 2 * I22 + I10)
    put("b113", "s23s23", -2 * (2 * I22 + I10))
    # b123 = 2 [-I8 s23 + I13 c23 + I18 s23]
    put("b123", "s23", 2 * (I18 - I8))
    put("b123", "c23", 2 * I13)
    # b223 = 2 [I5 c3 - I12 s3 + I16 c3]
    put("b223", "c3", 2 * (I5 + I16))
    put("b223", "s3", -2 * I12)
    # c12 = I4 c2 - I8 s23 - I9 s2 + I13 c23 + I18 s23
    put("c12", "c2", I4)
    put("c12", "s23", I18 - I8)
    put("c12", "s2", -I9)
    put("c12", "c23", I13)
    # G2 = g1 c2 + g2 s23 + g3 s2 + g4 c23 + g5 s23 ;  G3 = g2 s23 + g4 c23 + g5 s23
    put("G2", "c2", g1)
    put("G2", "s23", g2 + g5)
    put("G2", "s2", g3)
    put("G2", "c23", g4)
    put("G3", "s23", g2 + g5)
    put("G3", "c23", g4)
    return W @ _NAMED_TO_OUTPUTS


def basis(q: np.ndarray) -> np.ndarray:
    """Trigonometric basis functions of the model.

    Parameters
    ----------
    q : ndarray, shape (N, 3)
        Joint angles (rad).

    Returns
    -------
    ndarray, shape (N, K)
        The functions named in :data:`BASIS`.
    """
    a = q @ _ANGLES
    trig = np.concatenate((np.ones((q.shape[0], 1)), np.sin(a), np.cos(a)), axis=1)
    return np.concatenate((trig, trig[:, _PROD_LEFT] * trig[:, _PROD_RIGHT]), axis=1)


# adj (row-major) = m[A] m[B] - m[C] m[D], entry by entry
_ADJ_A, _ADJ_B, _ADJ_C, _ADJ_D = (
    [4, 2, 1, 5, 0, 2, 3, 1, 0],
    [8, 7, 5, 6, 8, 3, 7, 6, 4],
    [5, 1, 2, 3, 2, 0, 4, 0, 1],
    [7, 8, 4, 8, 6, 5, 6, 7, 3],
)
_ADJ_LEFT = np.array(_ADJ_A + _ADJ_C)
_ADJ_RIGHT = np.array(_ADJ_B + _ADJ_D)


def solve3(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``m x = b`` for a batch of 3x3 systems in closed form (Cramer's rule).

    Parameters
    ----------
    m : ndarray, shape (N, 9)
        Row-major matrices; M is symmetric positive definite here, with a
        condition number of order 10, so the adjugate form is accurate.
    b : ndarray, shape (N, 3)

    Returns
    -------
    ndarray, shape (N, 3)
    """
    left = m[:, _ADJ_LEFT]
    right = m[:, _ADJ_RIGHT]
    prod = left * right
    adj = prod[:, :9] - prod[:, 9:]
    det = m[:, 0] * adj[:, 0] + m[:, 1] * adj[:, 3] + m[:, 2] * adj[:, 6]
    x = row_dot(adj.reshape(-1, 3, 3), b)
    return x / det[:, None]


def row_dot(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``m @ v`` for a batch, (N, R, C) times (N, C) -> (N, R), as elementwise products
    summed in a fixed order. Not ``matmul``: numpy picks BLAS or its own loop by the
    batch's size and layout, and the last bits of a run must not depend on its batch."""
    return (m * v[:, None, :]).sum(axis=-1)


class DynamicsTerms(NamedTuple):
    """Model terms at a batch of configurations (row-major flat matrices)."""

    inertia: np.ndarray      # (N, 9)   M(q), kg m^2
    christoffel: np.ndarray  # (N, 3, 9) Gamma_i{jk}, kg m^2
    gravity: np.ndarray      # (N, 3)   G(q), N m


class Puma560:
    """PUMA 560 joints 1 to 3 (AKB model), evaluated over a leading batch axis.

    Parameters
    ----------
    params : Puma560Params, optional
        Constants for one plant, shape (P,), or for a batch of N plants, (N, P).
        Default: the published nominal values.
    viscous : array_like, shape (3,) or (N, 3), optional
        Viscous friction coefficients (N m s/rad). Off (zero) by default.
    coulomb : array_like, shape (3,) or (N, 3), optional
        Coulomb friction levels (N m). Off (zero) by default.
    coulomb_velocity : float
        Velocity scale (rad/s) of the ``tanh`` that smooths the Coulomb sign,
        so that the fixed-step integrator sees a Lipschitz right-hand side.
    """

    n = 3  # joints

    def __init__(
        self,
        params: Puma560Params | None = None,
        *,
        viscous: np.ndarray | None = None,
        coulomb: np.ndarray | None = None,
        coulomb_velocity: float = 1e-3,
    ) -> None:
        self.params = Puma560Params.nominal() if params is None else params
        self._W = coefficient_matrix(self.params)
        self._batched_params = self.params.batch_size is not None
        self.viscous = joint_array(viscous, "viscous")
        self.coulomb = joint_array(coulomb, "coulomb")
        if coulomb_velocity <= 0:
            raise ValueError(f"coulomb_velocity must be positive, got {coulomb_velocity}")
        self.coulomb_velocity = float(coulomb_velocity)
        self.has_friction = bool(np.any(self.viscous) or np.any(self.coulomb))

    @property
    def coefficients(self) -> np.ndarray:
        """The coefficient matrix W of ``phi(q) @ W`` (read-only), shape (16, 39), or
        (N, 16, 39) for batched constants: what the compiled kernel evaluates."""
        view = self._W.view()
        view.setflags(write=False)
        return view

    # --- core, on (N, 3) arrays ---------------------------------------------------
    def terms(self, q: np.ndarray) -> DynamicsTerms:
        """M, the Christoffel symbols and G at ``q`` of shape (N, 3)."""
        phi = basis(q)
        # einsum's own loops, not BLAS: a BLAS product's blocking (and so its last
        # bits) depends on how many rows it gets, and a run's bits must not depend on
        # the batch it runs in
        if self._batched_params:
            out = np.einsum("nk,nkj->nj", phi, self._W)
        else:
            out = np.einsum("nk,kj->nj", phi, self._W)
        return DynamicsTerms(out[:, :9], out[:, 9:36].reshape(-1, 3, 9), out[:, 36:])

    @staticmethod
    def coriolis_from(christoffel: np.ndarray, qd: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``C(q, qd) v`` from precomputed Christoffel symbols, shape (N, 3).

        ``(C v)_i = sum_jk Gamma_ijk v_j qd_k``; with ``v = qd`` this is the
        Coriolis and centrifugal vector.
        """
        outer = (v[:, :, None] * qd[:, None, :]).reshape(-1, 9)
        return row_dot(christoffel, outer)

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing motion (N m), shape like ``qd``."""
        return self.viscous * qd + self.coulomb * np.tanh(qd / self.coulomb_velocity)

    def accel2(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics on (N, 3) arrays without shape handling (the hot path)."""
        M, Gam, G = self.terms(q)
        rhs = tau - self.coriolis_from(Gam, qd, qd) - G
        if self.has_friction:
            rhs = rhs - self.friction(qd)
        return solve3(M, rhs)

    def model_torque(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                     qdd_r: np.ndarray) -> np.ndarray:
        """``M(q) qdd_r + C(q, qd) qd_r + G(q)`` on (N, 3) arrays: the model term of the
        Slotine-Li laws (C in Christoffel form), in a fixed summation order."""
        M, Gam, G = self.terms(q)
        return row_dot(M.reshape(-1, 3, 3), qdd_r) + self.coriolis_from(Gam, qd, qd_r) + G

    def gravity2(self, q: np.ndarray) -> np.ndarray:
        """G(q) on (N, 3) arrays (the hot path of :meth:`gravity`)."""
        return self.terms(q).gravity

    # --- public API, any leading shape ----------------------------------------------
    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix M(q) (kg m^2), shape (..., 3, 3)."""
        q2, lead = _flat(q)
        return self.terms(q2).inertia.reshape(lead + (3, 3))

    def christoffel(self, q: np.ndarray) -> np.ndarray:
        """Christoffel symbols Gamma_ijk of M (kg m^2), shape (..., 3, 3, 3)."""
        q2, lead = _flat(q)
        return self.terms(q2).christoffel.reshape(lead + (3, 3, 3))

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal vector B[qd qd] + C[qd^2] (N m), shape (..., 3)."""
        q2, lead = _flat(q)
        qd2, _ = _flat(np.broadcast_to(qd, q.shape))
        return self.coriolis_from(self.terms(q2).christoffel, qd2, qd2).reshape(lead + (3,))

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Christoffel-form Coriolis matrix C(q, qd) (N m s), shape (..., 3, 3)."""
        q2, lead = _flat(q)
        qd2, _ = _flat(np.broadcast_to(qd, q.shape))
        gam = self.terms(q2).christoffel.reshape(-1, 3, 3, 3)
        return (gam @ qd2[:, None, :, None])[..., 0].reshape(lead + (3, 3))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque G(q) = dV/dq (N m), shape (..., 3)."""
        q2, lead = _flat(q)
        return self.terms(q2).gravity.reshape(lead + (3,))

    def accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations qdd (rad/s^2) for applied torque ``tau``, shape (..., 3).

        Solves ``M qdd = tau - C(q, qd) qd - G(q) - friction(qd)`` in closed form.
        """
        q2, lead = _flat(q)
        qd2, _ = _flat(np.broadcast_to(qd, q.shape))
        tau2, _ = _flat(np.broadcast_to(tau, q.shape))
        return self.accel2(q2, qd2, tau2).reshape(lead + (3,))

    def potential(self, q: np.ndarray) -> np.ndarray:
        """Gravitational potential energy V(q) (J, up to a constant), shape (...)."""
        p = self.params
        s2, c2 = np.sin(q[..., 1]), np.cos(q[..., 1])
        s23, c23 = np.sin(q[..., 1] + q[..., 2]), np.cos(q[..., 1] + q[..., 2])
        # V = g1 s2 - g2 c23 - g3 c2 + g4 s23 - g5 c23, so that dV/dq = G
        return p["g1"] * s2 - (p["g2"] + p["g5"]) * c23 - p["g3"] * c2 + p["g4"] * s23

    def energy(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Total energy 1/2 qd^T M qd + V(q) (J), shape (...)."""
        M = self.inertia(q)
        kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, M, qd)
        return kinetic + self.potential(q)


def joint_array(value, name: str, n: int | None = None) -> np.ndarray:
    """Per-joint values as an array broadcastable to (N, n): a scalar gives (n,), (n,)
    and (N, n) stay; ``None`` gives zeros. Gains and friction coefficients use it.
    ``n`` defaults to the values' own length (3 for a scalar or None: the paper's arm)."""
    arr = np.zeros(n or 3) if value is None else np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n or 3, float(arr))
    if arr.ndim > 2 or arr.shape[-1] < 1 or (n is not None and arr.shape[-1] != n):
        want = n or "n"
        raise ValueError(f"{name} must be a scalar, {want} values or (N, {want}) values, "
                         f"got {arr.shape}")
    return arr


def _flat(x: np.ndarray) -> tuple[np.ndarray, tuple[int, ...]]:
    """View joint vectors of shape (..., 3) as (N, 3), and return the leading shape."""
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"joint vectors must have a last axis of length 3, got shape {x.shape}")
    return x.reshape(-1, 3), x.shape[:-1]
