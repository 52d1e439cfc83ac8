"""A serial chain of rigid bodies: the dynamics of any serial arm, over a batch axis.

The chain is read from a URDF (:mod:`pumactl.plant.urdf`) or a DH table
(:mod:`pumactl.plant.dh`); both end as the same :class:`Chain`. Conventions, as URDF
and Pinocchio take them:

- body ``i`` is moved by joint ``i``; its frame is the joint's frame after the motion;
- joint ``i`` sits at the fixed transform ``origin`` (rotation ``R``, translation ``p``)
  from body ``i - 1``'s frame (the base's for the first joint), and turns about (or
  slides along) its unit ``axis``, given in its own frame;
- each body's inertia is its mass, its centre of mass and its inertia tensor about the
  centre of mass, all in the body's frame;
- gravity is -9.81 m/s^2 along the base's z axis.

The algorithms are Featherstone's (Rigid Body Dynamics Algorithms, 2008), on spatial
vectors ``[angular; linear]`` in body coordinates: the recursive Newton-Euler
algorithm (RNEA, ch. 5.3) for the inverse dynamics, the bias and gravity, and the
composite-rigid-body algorithm (CRBA, ch. 6.2) for the joint-space inertia. The
Christoffel-form Coriolis matrix comes from the Coriolis vector by polarisation (see
:meth:`Chain.coriolis_times`). Every array carries a leading batch shape; the
products are einsum's own loops, so a run's bits do not depend on its batch.

Per joint, what URDF does not carry: the reflected rotor inertia (``armature``, added
to M's diagonal), viscous friction and a Coulomb level per direction of motion, smoothed
as ``tanh(qd / coulomb_velocity)`` like :class:`pumactl.plant.Puma560`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pumactl.plant.spatial import Inertial, cross_force, cross_motion, rotation_about, skew

GRAVITY = 9.81  # m/s^2, along -z of the base frame (URDF's and Pinocchio's default)
REVOLUTE, PRISMATIC = "revolute", "prismatic"


@dataclass(frozen=True)
class Joint:
    """One moving joint and the body it moves.

    ``origin_rotation`` (3, 3) and ``origin_translation`` (3,) place the joint's frame
    in the previous body's; ``axis`` (3,) is a unit vector in the joint's frame;
    ``limits`` are (lower, upper) in rad or m (infinite when absent)."""

    name: str
    kind: str
    origin_rotation: np.ndarray
    origin_translation: np.ndarray
    axis: np.ndarray
    body: Inertial
    limits: tuple[float, float] = (-np.inf, np.inf)


@dataclass(frozen=True)
class JointFriction:
    """Per joint (n,): reflected rotor inertia (kg m^2 or kg), viscous friction
    (N m s/rad), and the Coulomb level when moving forward and backward (N m, both
    positive: the torque opposes the motion)."""

    armature: np.ndarray
    viscous: np.ndarray
    coulomb_forward: np.ndarray
    coulomb_backward: np.ndarray

    @staticmethod
    def zeros(n: int) -> JointFriction:
        z = np.zeros(n)
        return JointFriction(z, z, z, z)


@dataclass
class Chain:
    """A serial chain's dynamics with the interface of :class:`pumactl.plant.Puma560`:
    ``inertia``, ``coriolis``, ``coriolis_matrix``, ``gravity``, ``accel``, ``energy``
    over any leading shape, and ``n`` joints.

    Parameters
    ----------
    joints : list of Joint
        Root to tip.
    friction : JointFriction, optional
        Armature and friction per joint (none by default).
    coulomb_velocity : float
        Velocity scale (rad/s or m/s) of the ``tanh`` that smooths the Coulomb sign.
    name : str
        What the chain is called in messages.
    """

    joints: list[Joint]
    friction: JointFriction | None = None
    coulomb_velocity: float = 1e-3
    name: str = "chain"
    consistency: str = "strict"  # what its inertias satisfy (pumactl.plant.urdf)
    _spatial: np.ndarray = field(init=False, repr=False)
    _motion: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = len(self.joints)
        if n == 0:
            raise ValueError(f"{self.name}: the chain has no moving joint")
        if self.friction is None:
            self.friction = JointFriction.zeros(n)
        if self.coulomb_velocity <= 0:
            raise ValueError(f"coulomb_velocity must be positive, got {self.coulomb_velocity}")
        self._spatial = np.stack([j.body.spatial() for j in self.joints])      # (n, 6, 6)
        s = np.zeros((n, 6))
        for i, j in enumerate(self.joints):  # the motion subspace: [axis; 0] or [0; axis]
            if j.kind == REVOLUTE:
                s[i, :3] = j.axis
            else:
                s[i, 3:] = j.axis
        self._motion = s
        self.has_friction = bool(np.any(self.friction.viscous)
                                 or np.any(self.friction.coulomb_forward)
                                 or np.any(self.friction.coulomb_backward))

    @property
    def n(self) -> int:
        """The number of moving joints."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def describe(self) -> dict:
        """The arm as a run record keeps it: joints, the masses they move, friction."""
        f = self.friction
        return {"arm": self.name, "joints": self.joint_names,
                "kinds": [j.kind for j in self.joints],
                "masses_kg": [float(j.body.mass) for j in self.joints],
                "armature": f.armature.tolist(), "viscous": f.viscous.tolist(),
                "coulomb_forward": f.coulomb_forward.tolist(),
                "coulomb_backward": f.coulomb_backward.tolist()}

    # --- kinematics ------------------------------------------------------------------
    def _transforms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, body ``i``'s frame in body ``i - 1``'s: rotation (N, n, 3, 3) and
        translation (N, n, 3), at ``q`` (N, n)."""
        N = q.shape[0]
        rot = np.empty((N, self.n, 3, 3))
        trans = np.empty((N, self.n, 3))
        for i, j in enumerate(self.joints):
            if j.kind == REVOLUTE:
                rot[:, i] = np.einsum("ab,nbc->nac", j.origin_rotation,
                                      rotation_about(j.axis, q[:, i]))
                trans[:, i] = j.origin_translation
            else:
                rot[:, i] = j.origin_rotation
                trans[:, i] = j.origin_translation + np.einsum(
                    "ab,b,n->na", j.origin_rotation, j.axis, q[:, i])
        return rot, trans

    @staticmethod
    def _motion_transform(rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
        """Featherstone's X (N, 6, 6) taking motion vectors from the parent's coordinates
        to the child's, for the child's frame at ``rot`` (N, 3, 3), ``trans`` (N, 3)."""
        e = np.swapaxes(rot, -1, -2)
        x = np.zeros(rot.shape[:-2] + (6, 6))
        x[..., :3, :3] = e
        x[..., 3:, 3:] = e
        x[..., 3:, :3] = -np.einsum("...ab,...bc->...ac", e, skew(trans))
        return x

    def _transform_chain(self, q: np.ndarray) -> np.ndarray:
        rot, trans = self._transforms(q)
        return self._motion_transform(rot, trans)  # (N, n, 6, 6)

    def body_poses(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each body's frame in the base frame: rotations (..., n, 3, 3) and origins
        (..., n, 3)."""
        q2, lead = _flat(q, self.n)
        rot, trans = self._transforms(q2)
        R = np.empty_like(rot)
        p = np.empty_like(trans)
        R_acc = np.broadcast_to(np.eye(3), rot[:, 0].shape)
        p_acc = np.zeros(trans[:, 0].shape)
        for i in range(self.n):
            p_acc = p_acc + np.einsum("nab,nb->na", R_acc, trans[:, i])
            R_acc = np.einsum("nab,nbc->nac", R_acc, rot[:, i])
            R[:, i], p[:, i] = R_acc, p_acc
        return R.reshape(lead + R.shape[1:]), p.reshape(lead + p.shape[1:])

    # --- dynamics on (N, n) arrays ---------------------------------------------------
    def rnea(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *,
             gravity: float = GRAVITY) -> np.ndarray:
        """Inverse dynamics of the rigid bodies: ``M(q) qdd + C(q, qd) qd + g(q)``
        (armature and friction excluded), on (N, n) arrays."""
        X = self._transform_chain(q)
        S, I = self._motion, self._spatial
        N = q.shape[0]
        v = np.zeros((N, 6))
        a = np.zeros((N, 6))
        a[:, 5] = gravity  # the base accelerates upwards: gravity on every body
        forces = np.empty((N, self.n, 6))
        for i in range(self.n):
            vj = S[i] * qd[:, i, None]
            v = np.einsum("nab,nb->na", X[:, i], v) + vj
            a = np.einsum("nab,nb->na", X[:, i], a) + S[i] * qdd[:, i, None] \
                + cross_motion(v, vj)
            Iv = np.einsum("ab,nb->na", I[i], v)
            forces[:, i] = np.einsum("ab,nb->na", I[i], a) + cross_force(v, Iv)
        tau = np.empty((N, self.n))
        f = np.zeros((N, 6))
        for i in range(self.n - 1, -1, -1):
            f = forces[:, i] + f
            tau[:, i] = f @ S[i]
            f = np.einsum("nba,nb->na", X[:, i], f)  # into the parent's coordinates
        return tau

    def crba(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia of the rigid bodies (N, n, n), armature excluded."""
        X = self._transform_chain(q)
        S = self._motion
        N = q.shape[0]
        composite = np.broadcast_to(self._spatial, (N,) + self._spatial.shape).copy()
        for i in range(self.n - 1, 0, -1):  # each body's composite into its parent's
            composite[:, i - 1] += np.einsum("nba,nbc,ncd->nad", X[:, i], composite[:, i],
                                             X[:, i])
        M = np.empty((N, self.n, self.n))
        for i in range(self.n):
            F = np.einsum("nab,b->na", composite[:, i], S[i])
            M[:, i, i] = F @ S[i]
            for j in range(i - 1, -1, -1):
                F = np.einsum("nba,nb->na", X[:, j + 1], F)
                M[:, i, j] = M[:, j, i] = F @ S[j]
        return M

    def _friction(self, qd: np.ndarray) -> np.ndarray:
        f = self.friction
        level = np.where(qd > 0, f.coulomb_forward, f.coulomb_backward)
        return f.viscous * qd + level * np.tanh(qd / self.coulomb_velocity)

    def _accel(self, q, qd, tau) -> np.ndarray:
        M = self.crba(q) + np.diag(self.friction.armature)
        rhs = tau - self.rnea(q, qd, np.zeros_like(q))
        if self.has_friction:
            rhs = rhs - self._friction(qd)
        return _solve(M, rhs)

    def accel2(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics on (N, n) arrays (the loop's hot path)."""
        return self._accel(q, qd, tau)

    def model_torque(self, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray,
                     qdd_r: np.ndarray) -> np.ndarray:
        """``M(q) qdd_r + C(q, qd) qd_r + g(q)`` with the armature, on (N, n) arrays: the
        model term of the Slotine-Li laws, C in Christoffel form (three Newton-Euler
        passes: gravity and ``M qdd_r`` in one, C by polarisation in two)."""
        z = np.zeros_like(q)
        return (self.rnea(q, z, qdd_r) + self.friction.armature * qdd_r
                + 0.25 * (self.rnea(q, qd_r + qd, z, gravity=0.0)
                          - self.rnea(q, qd_r - qd, z, gravity=0.0)))

    def gravity2(self, q: np.ndarray) -> np.ndarray:
        """g(q) on (N, n) arrays."""
        z = np.zeros_like(q)
        return self.rnea(q, z, z)

    # --- public API, any leading shape -----------------------------------------------
    def inertia(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix M(q) with the armature (kg m^2), shape (..., n, n)."""
        q2, lead = _flat(q, self.n)
        M = self.crba(q2) + np.diag(self.friction.armature)
        return M.reshape(lead + (self.n, self.n))

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Coriolis and centrifugal vector C(q, qd) qd (N m), shape (..., n)."""
        q2, lead = _flat(q, self.n)
        qd2, _ = _flat(np.broadcast_to(qd, np.shape(q)), self.n)
        return self.rnea(q2, qd2, np.zeros_like(q2), gravity=0.0).reshape(lead + (self.n,))

    def coriolis_times(self, q: np.ndarray, qd: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Christoffel-form ``C(q, qd) v`` (N m), shape (..., n): the term the
        passivity-based laws take with ``v = qd_r``.

        The Coriolis vector ``c(qd) = C(q, qd) qd`` is the quadratic form of the
        Christoffel symbols, symmetric in their last two indices, so their bilinear form
        is ``C(q, qd) v = (c(v + qd) - c(v - qd)) / 4``: two Newton-Euler passes, and the
        C for which ``Mdot - 2 C`` is skew-symmetric.
        """
        q2, lead = _flat(q, self.n)
        qd2, _ = _flat(np.broadcast_to(qd, np.shape(q)), self.n)
        v2, _ = _flat(np.broadcast_to(v, np.shape(q)), self.n)
        z = np.zeros_like(q2)
        out = 0.25 * (self.rnea(q2, v2 + qd2, z, gravity=0.0)
                      - self.rnea(q2, v2 - qd2, z, gravity=0.0))
        return out.reshape(lead + (self.n,))

    def coriolis_matrix(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Christoffel-form Coriolis matrix C(q, qd) (N m s), shape (..., n, n)."""
        eye = np.eye(self.n)
        cols = [self.coriolis_times(q, qd, np.broadcast_to(eye[k], np.shape(q)))
                for k in range(self.n)]
        return np.stack(cols, -1)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) = dV/dq (N m), shape (..., n)."""
        q2, lead = _flat(q, self.n)
        z = np.zeros_like(q2)
        return self.rnea(q2, z, z).reshape(lead + (self.n,))

    def friction_torque(self, qd: np.ndarray) -> np.ndarray:
        """Friction torque opposing motion (N m), shape like ``qd``."""
        return self._friction(np.asarray(qd, dtype=float))

    def accel(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint accelerations for applied torque ``tau``, shape (..., n): solves
        ``(M + armature) qdd = tau - C qd - g - friction(qd)``."""
        q2, lead = _flat(q, self.n)
        qd2, _ = _flat(np.broadcast_to(qd, np.shape(q)), self.n)
        tau2, _ = _flat(np.broadcast_to(tau, np.shape(q)), self.n)
        return self._accel(q2, qd2, tau2).reshape(lead + (self.n,))

    def potential(self, q: np.ndarray) -> np.ndarray:
        """Gravitational potential energy (J, zero with every centre of mass at the
        base's height), shape (...)."""
        R, p = self.body_poses(q)
        com = np.stack([j.body.com for j in self.joints])  # (n, 3)
        z = p[..., 2] + np.einsum("...ib,ib->...i", R[..., 2, :], com)
        mass = np.array([j.body.mass for j in self.joints])
        return GRAVITY * z @ mass

    def energy(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Total energy 1/2 qd^T M qd + V(q) (J), shape (...)."""
        M = self.inertia(q)
        kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, M, qd)
        return kinetic + self.potential(q)


def _solve(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``M x = b`` for symmetric positive definite M (N, n, n), by Cholesky, row by
    row (a run's bits do not depend on its batch)."""
    L = np.linalg.cholesky(M)
    y = np.empty_like(b)
    n = b.shape[1]
    for i in range(n):
        y[:, i] = (b[:, i] - np.einsum("nk,nk->n", L[:, i, :i], y[:, :i])) / L[:, i, i]
    x = np.empty_like(b)
    for i in range(n - 1, -1, -1):
        x[:, i] = (y[:, i] - np.einsum("nk,nk->n", L[:, i + 1:, i], x[:, i + 1:])) \
            / L[:, i, i]
    return x


def _flat(x, n: int) -> tuple[np.ndarray, tuple[int, ...]]:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (n,):
        raise ValueError(f"expected a last axis of {n} joints, got shape {x.shape}")
    lead = x.shape[:-1]
    return x.reshape(-1, n), lead


class ChainBatch:
    """A batch whose members run different draws of one arm (a Monte Carlo box over its
    link parameters), in numpy: each member's rows through its own :class:`Chain`."""

    def __init__(self, chains: list[Chain]) -> None:
        self.chains = list(chains)
        self.chain = self.chains[0]
        self.n = self.chain.n

    def __getattr__(self, name):  # describe, inertia of the first member, ...
        return getattr(self.chain, name)

    def _rows(self, method: str, *arrays) -> np.ndarray:
        N = arrays[0].shape[0]
        pick = (lambda m: self.chains[m]) if len(self.chains) > 1 else (lambda m: self.chain)
        return np.concatenate([getattr(pick(m), method)(*(np.broadcast_to(
            x, (N, self.n))[m:m + 1] for x in arrays)) for m in range(N)])

    def accel2(self, q, qd, tau):
        return self._rows("accel2", q, qd, tau)

    def model_torque(self, q, qd, qd_r, qdd_r):
        return self._rows("model_torque", q, qd, qd_r, qdd_r)

    def gravity2(self, q):
        return self._rows("gravity2", q)
