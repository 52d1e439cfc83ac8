"""Spatial algebra for the serial-chain plant (Featherstone, Rigid Body Dynamics
Algorithms, 2008, ch. 2): rotations, cross products of motion and force vectors
``[angular; linear]`` over a batch axis, and rigid-body inertias."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix of ``v`` (..., 3): ``skew(v) @ w == cross(v, w)``."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    return np.stack([np.stack([z, -v[..., 2], v[..., 1]], -1),
                     np.stack([v[..., 2], z, -v[..., 0]], -1),
                     np.stack([-v[..., 1], v[..., 0], z], -1)], -2)


def rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation by ``angle`` (...,) rad about the unit ``axis`` (3,),
    shape (..., 3, 3)."""
    k = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    rx = rotation_about(np.array([1.0, 0, 0]), np.asarray(r))
    ry = rotation_about(np.array([0, 1.0, 0]), np.asarray(p))
    rz = rotation_about(np.array([0, 0, 1.0]), np.asarray(y))
    return rz @ ry @ rx


@dataclass(frozen=True)
class Inertial:
    """A rigid body's mass (kg), centre of mass (m, (3,)) and inertia tensor about the
    centre of mass (kg m^2, (3, 3)), in the body's frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @staticmethod
    def none() -> Inertial:
        return Inertial(0.0, np.zeros(3), np.zeros((3, 3)))

    def moved(self, rotation: np.ndarray, translation: np.ndarray) -> Inertial:
        """The same body seen from a frame in which this body's frame sits at
        ``rotation``, ``translation``."""
        return Inertial(self.mass, rotation @ self.com + translation,
                        rotation @ self.inertia @ rotation.T)

    def plus(self, other: Inertial) -> Inertial:
        """Two bodies, rigidly joined, as one (both in the same frame)."""
        m = self.mass + other.mass
        if m == 0.0:
            return Inertial(0.0, np.zeros(3), self.inertia + other.inertia)
        com = (self.mass * self.com + other.mass * other.com) / m
        # parallel axis: each tensor to the common centre of mass
        def shifted(b: Inertial) -> np.ndarray:
            d = b.com - com
            return b.inertia + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
        return Inertial(m, com, shifted(self) + shifted(other))

    def spatial(self) -> np.ndarray:
        """The 6x6 spatial inertia about the frame's origin (Featherstone eq. 2.63)."""
        c = skew(self.com)
        out = np.zeros((6, 6))
        out[:3, :3] = self.inertia + self.mass * c @ c.T
        out[:3, 3:] = self.mass * c
        out[3:, :3] = self.mass * c.T
        out[3:, 3:] = self.mass * np.eye(3)
        return out

    @property
    def is_empty(self) -> bool:
        return self.mass == 0.0 and not np.any(self.inertia)


def cross_motion(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``v x m`` for motion vectors (N, 6) (Featherstone's crm)."""
    w, u = v[:, :3], v[:, 3:]
    return np.concatenate([np.cross(w, m[:, :3]),
                           np.cross(w, m[:, 3:]) + np.cross(u, m[:, :3])], axis=1)


def cross_force(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``v x* f`` for a motion vector and a force vector (N, 6) (crf)."""
    w, u = v[:, :3], v[:, 3:]
    return np.concatenate([np.cross(w, f[:, :3]) + np.cross(u, f[:, 3:]),
                           np.cross(w, f[:, 3:])], axis=1)
