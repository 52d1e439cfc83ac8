"""A law's arrays as the compiled loop takes them (:mod:`pumactl.sim.kernel`): its
gains per member and its tuner's constants."""

from __future__ import annotations

import numpy as np


def per_member(x, n: int) -> np.ndarray:
    """A scalar, (3,) or (N, 3) value as a contiguous (N, 3) float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))


def tuner_constants(tuner) -> np.ndarray:
    """A :class:`~pumactl.control.tuning.LambdaTuner`'s constants as every compiled loop's
    ``lambda_tuning_step`` takes them: (r_min, alpha_min, alpha_max, eps)."""
    return np.array([tuner.r_min, tuner.alpha_min, tuner.alpha_max, tuner.eps])


def kernel_parameters(law, n: int) -> dict:
    """A :class:`~pumactl.control.lane_law.KernelLaw`'s arrays for ``n`` members: the gain
    stack (G, N, 3), the law's gains in order then the tuner's clamps, and the tuning
    (enabled, every, constants, lambda's row)."""
    rows = [per_member(law.params[name], n) for name in law.law.gains]
    tuner = law.tuner
    if tuner is None:
        tuning = (False, 1, np.zeros(4), 0)
    else:
        rows += [per_member(tuner.lambda_min, n), per_member(tuner.lambda_max, n)]
        tuning = (True, int(tuner.every), tuner_constants(tuner),
                  law.law.gains.index("lambda"))
    stack = np.stack(rows) if rows else np.zeros((0, n, 3))
    return {"gains": np.ascontiguousarray(stack), "tuning": tuning}
