"""The serial-chain plant's constants as the compiled code takes them: one arm, or a
batch's arms stacked (one per member), as arrays.

The compiled dynamics are generated per arm (:mod:`pumactl.plant.chain_codegen`) and
run by :mod:`pumactl.plant.chain_loop`; the numpy chain (:mod:`pumactl.plant.chain`) is
their reference.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pumactl.plant.chain import REVOLUTE, Chain
from pumactl.plant.compiled import numba


class ChainArrays(NamedTuple):
    """An arm's constants as the compiled functions take them (n joints); in a batch's
    (:func:`arrays_of` of a list) every array has a leading axis, one arm per member."""

    prismatic: np.ndarray   # (n,) 1 for a prismatic joint
    rot0: np.ndarray        # (n, 3, 3) the joint's frame in the previous body's
    pos0: np.ndarray        # (n, 3)
    axis: np.ndarray        # (n, 3) unit, in the joint's frame
    mass: np.ndarray        # (n,)
    mcom: np.ndarray        # (n, 3) mass times the centre of mass, body frame
    inertia: np.ndarray     # (n, 3, 3) rotational inertia about the body's origin
    armature: np.ndarray    # (n,)
    viscous: np.ndarray     # (n,)
    coulomb_forward: np.ndarray   # (n,)
    coulomb_backward: np.ndarray  # (n,)
    coulomb_velocity: float


def arrays_of(chains, *, friction: bool = True) -> ChainArrays:
    """The compiled functions' view of one chain or a batch's (a list, one per member:
    each array gets a leading axis of the list's length); friction zeroed when not
    ``friction`` (the controller's model)."""
    chains = [chains] if isinstance(chains, Chain) else list(chains)
    return ChainArrays(*(np.ascontiguousarray(np.stack(field)) for field in zip(
        *(_one(c, friction) for c in chains), strict=True)),
        float(chains[0].coulomb_velocity))


def _one(chain: Chain, friction: bool) -> tuple:
    js = chain.joints
    n = len(js)
    f = chain.friction
    zero = np.zeros(n)
    inertia = np.empty((n, 3, 3))
    for i, j in enumerate(js):  # about the body's origin: Ic + m (|c|^2 1 - c c^T)
        c = j.body.com
        inertia[i] = j.body.inertia + j.body.mass * (c @ c * np.eye(3) - np.outer(c, c))
    return (np.array([0.0 if j.kind == REVOLUTE else 1.0 for j in js]),
            np.stack([j.origin_rotation for j in js]),
            np.stack([j.origin_translation for j in js]), np.stack([j.axis for j in js]),
            np.array([j.body.mass for j in js]),
            np.stack([j.body.mass * j.body.com for j in js]), inertia,
            np.array(f.armature, dtype=float),
            np.array(f.viscous, dtype=float) if friction else zero,
            np.array(f.coulomb_forward, dtype=float) if friction else zero,
            np.array(f.coulomb_backward, dtype=float) if friction else zero)


def available() -> bool:
    return numba is not None


def _c(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)
