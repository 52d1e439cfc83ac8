"""The one paired comparison of two controllers on the same samples, with a typed verdict.

Runs that share a Monte Carlo draw (the same plant, noise seed and initial state)
form a pair, so the comparison is of the per-draw differences ``a - b``: their mean,
its standard error, and a two-standard-error verdict. ``pumactl reproduce`` (the
paper's claims), ``pumactl tune`` (the held-out check) and anything else that
compares two controllers use :func:`paired`; the reports render its
:class:`Comparison`, and nothing reads a verdict back out of text.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

# A paired difference this small relative to the means is floating-point rounding, not
# a difference between controllers, however small its standard error (the same gains
# reached through a search's unit box differ in their last bits).
ROUNDING = 1e-9


class Verdict(enum.Enum):
    """What a paired comparison says of ``a`` against ``b`` (lower is better)."""

    BETTER = "better"        # the mean difference is below minus two standard errors
    WORSE = "worse"          # above plus two standard errors
    SAME = "the same"        # the difference is at rounding level
    UNDECIDED = "undecided"  # within two standard errors, or fewer than two pairs


@dataclass(frozen=True)
class Comparison:
    """A paired comparison of ``a`` and ``b`` over the same draws (``a - b``).

    Attributes
    ----------
    mean_a, mean_b : float
        The mean of each over the pairs, in the unit of the compared quantity.
    difference : float
        Mean of ``a - b`` over the pairs (negative: ``a`` is better).
    standard_error : float
        Of that mean, ``std(a - b, ddof=1) / sqrt(n)``; NaN for fewer than two pairs.
    wins : int
        Pairs where ``a < b``.
    n : int
        Pairs with both values finite (a NaN, e.g. a diverged run, leaves its pair out).
    left_out : int
        Pairs left out for a NaN.
    """

    mean_a: float
    mean_b: float
    difference: float
    standard_error: float
    wins: int
    n: int
    left_out: int = 0

    @property
    def verdict(self) -> Verdict:
        if self.n < 2:
            return Verdict.UNDECIDED
        if abs(self.difference) <= ROUNDING * max(abs(self.mean_a), abs(self.mean_b)):
            return Verdict.SAME
        if self.difference < -2 * self.standard_error:
            return Verdict.BETTER
        if self.difference > 2 * self.standard_error:
            return Verdict.WORSE
        return Verdict.UNDECIDED

    @property
    def too_few(self) -> bool:
        """Fewer than two pairs: no standard error, so no verdict either way."""
        return self.n < 2


def paired(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Compare per-draw values ``a`` and ``b`` (S,), pair by pair.

    Parameters
    ----------
    a, b : ndarray, shape (S,)
        The same quantity for two controllers on the same S draws; lower is better.
        A pair with a NaN or an infinity in either is left out (counted in ``left_out``).

    Returns
    -------
    Comparison
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired: the two sides differ in shape, {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    left_out = int(keep.size - keep.sum())
    a, b = a[keep], b[keep]
    n = len(a)
    if n == 0:
        return Comparison(math.nan, math.nan, math.nan, math.nan, 0, 0, left_out)
    d = a - b
    # scaled, so that values near the float limit (a weight of 1e308) do not overflow the
    # squares into an infinite, or a zero, spread
    scale = float(np.max(np.abs(d))) if n else 0.0
    if n > 1 and math.isfinite(scale) and scale > 0:
        se = float((d / scale).std(ddof=1) * scale / math.sqrt(n))
    else:
        se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
    return Comparison(float(a.mean()), float(b.mean()), float(d.mean()), se,
                      int((d < 0).sum()), n, left_out)
