"""Type-1 fuzzy systems (paper eqs. 79 and 83), vectorised over a batch.

A fuzzy system with inputs x = (x_1, ..., x_n) and rules l = 1..M uses product
inference and centre-average defuzzification::

    f(x) = theta^T eps(x),   eps_l(x) = prod_i mu_{A_i^l}(x_i) / sum_l' prod_i mu_{A_i^l'}(x_i)

``eps`` are the normalised firing strengths (they sum to 1) and ``theta`` the
adjustable consequents. The rule base is the full grid of the inputs' fuzzy
sets, so M = prod_i (sets of input i). Everything is array arithmetic on a
leading batch axis: no Python loop over rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Partition:
    """The fuzzy sets of one input: ``n`` sets with centres spread over ``[low, high]``.

    Parameters
    ----------
    low, high : float or ndarray
        The universe; inputs outside it are clipped to it (the end sets are
        shoulders). Arrays give several universes at once (broadcast against
        the input's shape), for a bank of systems with one set count.
    n : int
        Number of sets, at least 2.
    shape : {"triangular", "gaussian"}
        Triangular sets form a partition of unity (memberships sum to 1 and at
        most two are nonzero). Gaussian sets have sigma = the centre spacing / 2.
    """

    low: float | np.ndarray
    high: float | np.ndarray
    n: int
    shape: str = "triangular"

    def __post_init__(self) -> None:
        if not np.all(np.asarray(self.high) > np.asarray(self.low)):
            raise ValueError(f"universe must have high > low, got [{self.low}, {self.high}]")
        if self.n < 2:
            raise ValueError(f"a partition needs at least 2 sets, got {self.n}")
        if self.shape not in ("triangular", "gaussian"):
            raise ValueError(f"shape must be 'triangular' or 'gaussian', got {self.shape!r}")

    @property
    def centres(self) -> np.ndarray:
        """Set centres, shape ``shape(low) + (n,)``."""
        low, high = np.asarray(self.low, dtype=float), np.asarray(self.high, dtype=float)
        return low[..., None] + (high - low)[..., None] * np.linspace(0.0, 1.0, self.n)

    @property
    def spacing(self) -> float | np.ndarray:
        return (np.asarray(self.high) - np.asarray(self.low)) / (self.n - 1)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """Membership of every set, shape ``x.shape + (n,)``."""
        x = np.clip(np.asarray(x, dtype=float), self.low, self.high)[..., None]
        d = (x - self.centres) / np.asarray(self.spacing)[..., None]
        if self.shape == "triangular":
            return np.clip(1.0 - np.abs(d), 0.0, None)
        return np.exp(-2.0 * d**2)  # sigma = spacing / 2


def active_pair(partition: Partition, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two active sets of a triangular partition: (index of the lower one, weight of
    the upper one). Set ``i0`` has membership ``1 - t`` and set ``i0 + 1`` has ``t``;
    every other set is 0. Shapes like ``x``.
    """
    if partition.shape != "triangular":
        raise ValueError("only a triangular partition has at most two active sets")
    return active_sets(x, partition.low, 1.0 / np.asarray(partition.spacing), partition.n)


def active_sets(x, low, inv_spacing, n: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`active_pair` from precomputed constants, with plain ufuncs (no np.clip):
    at 3 joints numpy's per-call overhead is the cost of the control step."""
    u = np.minimum(np.maximum((x - low) * inv_spacing, 0.0), n - 1)
    i0 = np.minimum(u.astype(np.intp), n - 2)
    return i0, u - i0


def firing_strengths(partitions: tuple[Partition, Partition], x1: np.ndarray,
                     x2: np.ndarray) -> np.ndarray:
    """Normalised firing strengths of a two-input grid rule base.

    Parameters
    ----------
    partitions : (Partition, Partition)
    x1, x2 : ndarray, same shape S (e.g. (N, 3): a batch of runs, one system per joint)

    Returns
    -------
    ndarray, shape S + (n1 * n2,)
        Rule (a, b) is at index ``a * n2 + b``; each vector sums to 1.
    """
    m1 = partitions[0].memberships(x1)
    m2 = partitions[1].memberships(x2)
    w = m1[..., :, None] * m2[..., None, :]
    w = w.reshape(w.shape[:-2] + (-1,))
    return w / w.sum(axis=-1, keepdims=True)


def evaluate(theta: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Centre-average output ``theta . eps`` over the last axis (eq. 83)."""
    return np.einsum("...l,...l->...", theta, eps)
