"""Model-free online tuning of the sliding slope (paper eqs. 104 to 106).

    lambda_new = lambda_old * alpha                                  (104)
    alpha = e^2 - (r_v - r_min)^2 / (1 + |e|) + r_min                (105)

Eq. 106, which defines r_v, is the most damaged formula of the OCR. Our
reading (a choice, see docs/model.md): r_v is the ratio of the error rate's
magnitude to its previous value at the last update,
``r_v = |edot_k| / max(|edot_prev|, eps)``, so that alpha > 1 (a steeper
surface) while the error is large and its rate steady, and alpha < 1 while the
rate swings (a sign of chattering or overshoot). To make it safe, alpha is
clamped to [alpha_min, alpha_max] per update, lambda to [lambda_min,
lambda_max], and the update runs at ``rate`` Hz, below the controller rate.
"""

from __future__ import annotations

import numpy as np


class LambdaTuner:
    """Per-joint multiplicative update of lambda, every ``every`` control periods.

    Parameters
    ----------
    lambda0 : ndarray, (3,) or (N, 3)
        Initial slope (1/s).
    every : int
        Controller samples between updates (controller rate / tuning rate).
    r_min, alpha_min, alpha_max : float
    lambda_min, lambda_max : ndarray, (3,) or (N, 3)
    eps : float
        Floor of the previous error rate in r_v (rad/s).
    """

    def __init__(self, *, lambda0, every: int, r_min: float, alpha_min: float,
                 alpha_max: float, lambda_min, lambda_max, eps: float = 1e-6) -> None:
        self.lambda0 = np.array(lambda0, dtype=float)
        self.every = max(1, int(every))
        self.r_min, self.alpha_min, self.alpha_max = r_min, alpha_min, alpha_max
        self.lambda_min = np.asarray(lambda_min, dtype=float)
        self.lambda_max = np.asarray(lambda_max, dtype=float)
        self.eps = eps
        self.reset(self.lambda0.shape[0] if self.lambda0.ndim == 2 else 1)

    def reset(self, n: int) -> None:
        self.lam = np.broadcast_to(self.lambda0, (n, np.shape(self.lambda0)[-1])).copy()
        self._edot_prev: np.ndarray | None = None
        self._count = 0

    def update(self, e: np.ndarray, edot: np.ndarray) -> np.ndarray:
        """Advance one control period; return lambda (N, 3) to use in it."""
        if self._count % self.every == 0:
            if self._edot_prev is not None:
                r_v = np.abs(edot) / np.maximum(np.abs(self._edot_prev), self.eps)
                alpha = e**2 - (r_v - self.r_min) ** 2 / (1 + np.abs(e)) + self.r_min
                alpha = np.clip(alpha, self.alpha_min, self.alpha_max)
                self.lam = np.clip(self.lam * alpha, self.lambda_min, self.lambda_max)
            self._edot_prev = edot.copy()
        self._count += 1
        return self.lam
