"""A law's arrays as the compiled loop takes them (:mod:`pumactl.sim.kernel`): its
gains per member, its tuner's constants and its fuzzy estimator's."""

from __future__ import annotations

import numpy as np

from pumactl.control.compiled import PARAMETERS


def per_member(x, n: int) -> np.ndarray:
    """A scalar, (3,) or (N, 3) value as a contiguous (N, 3) float array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (n, 3)))


def tuner_constants(tuner) -> np.ndarray:
    """A :class:`~pumactl.control.tuning.LambdaTuner`'s constants as every compiled loop's
    ``lambda_tuning_step`` takes them: (r_min, alpha_min, alpha_max, eps)."""
    return np.array([tuner.r_min, tuner.alpha_min, tuner.alpha_max, tuner.eps])


def kernel_parameters(law, controller, n: int) -> dict:
    """The law's arrays in the kernel's argument order: gains (N, 3), the tuner's
    constants and the fuzzy estimator's, with unused ones as small dummies."""
    g = {name: per_member(law.params.get(name, 1.0), n) for name in PARAMETERS}
    tuner = law.tuner
    if tuner is None:
        tuning = (False, 1, np.zeros(4), g["lambda"], g["lambda"])
    else:
        tuning = (True, int(tuner.every), tuner_constants(tuner),
                  per_member(tuner.lambda_min, n), per_member(tuner.lambda_max, n))
    fz = law.fuzzy
    if fz is None:
        fuzzy = (np.zeros(6, dtype=np.int64), np.zeros(5), np.zeros((2, 1)), 0)
    else:
        fuzzy = (np.array([len(fz.inputs), fz.q_sets, fz.x_sets, fz.model_free, fz.adapt, 0,
                           *fz.inputs], dtype=np.int64),
                 np.array([fz.theta_max, fz.accel_gain, fz.q_low, fz.q_inv,
                           float(controller.rate)]),
                 np.ascontiguousarray(np.array([fz.x_low, fz.x_inv], dtype=float)
                                      .reshape(2, -1)),
                 fz.q_sets * fz.x_sets)
    return {"gains": tuple(g[name] for name in PARAMETERS), "tuning": tuning, "fuzzy": fuzzy}
