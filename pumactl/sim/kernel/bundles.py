"""The lane loop's arguments, in bundles (one type per argument: one compilation).

A loop unpacks them by name, with the statements :func:`unpacking` writes: the kernel's
lane loop (``pumactl.sim.kernel.loop._loop``, where a test holds its lines to these)
and the FPGA plugin's generated loop (which inserts them). A field added to a bundle
cannot shift the others.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class PlantArrays(NamedTuple):
    """The plant: sparse dynamics (``sparse(coefficients)``), friction per member."""

    pk: np.ndarray
    pj: np.ndarray
    pw: np.ndarray
    visc: np.ndarray         # (N, 3) viscous friction
    coul: np.ndarray         # (N, 3) Coulomb friction
    cvel: float              # the Coulomb term's smoothing velocity, rad/s
    friction: bool


class LawArrays(NamedTuple):
    """The kernel's law (:class:`pumactl.control.lane_law.KernelLaw`): the controller's
    model, the law's gains and constants, its velocity source and lambda tuning."""

    mk: np.ndarray
    mj: np.ndarray
    mw: np.ndarray
    model: bool              # the law reads the model's terms (they are computed)
    gain_stack: np.ndarray   # (G, N, 3): the law's gains in order, then the tuner's
    #                          lambda_min and lambda_max rows when it is tuned
    velocity_difference: bool
    lambda_tuning: bool
    tuning_every: int
    tuning_consts: np.ndarray
    lam_row: int             # lambda's row among the gains (the tuner rewrites it)
    ints: np.ndarray         # the law's integer constants
    reals: np.ndarray        # the law's real constants
    n_signals: int           # the law's own recorded signals (its record writes them)


class Drive(NamedTuple):
    """What drives the loop: the reference (T, N or 1, 3), the disturbance, the limit."""

    rq: np.ndarray
    rqd: np.ndarray
    rqdd: np.ndarray
    levels: np.ndarray
    level_index: np.ndarray
    inject: int              # INJECT[...]
    limit: np.ndarray        # (N, 3) torque limit, N m
    has_limit: bool


class Start(NamedTuple):
    """Where the members start and the bounds that mark a divergence."""

    max_q: float
    max_qd: float
    q0: np.ndarray
    qd0: np.ndarray


class Records(NamedTuple):
    """The series the loop writes (``record``), or (1, 1, 3) dummies."""

    record: bool
    rec_q: np.ndarray
    rec_v: np.ndarray
    rec_tau: np.ndarray
    rec_s: np.ndarray
    rec_x: np.ndarray
    x_slots: np.ndarray      # rows of F, theta_norm, lambda in rec_x, or -1


class MetricState(NamedTuple):
    """The streamed metrics (``measure``): accumulators and the settling set-up."""

    measure: bool
    acc: np.ndarray
    k_tail: int
    k_after: int
    m_start: np.ndarray
    m_den: np.ndarray
    has_step: bool
    band: float
    deadband: float


class Divergence(NamedTuple):
    """Per member: when and at which joint it diverged, and its valid samples."""

    diverged_time: np.ndarray
    diverged_joint: np.ndarray
    valid: np.ndarray


# The loop's bundle arguments in order, by the name the loops give them; the law's
# bundle is the loop's own (LawArrays here, a plugin's in its generated loop).
LOOP_ARGUMENTS = (("plant", PlantArrays), ("law_arrays", LawArrays), ("drive", Drive),
                  ("start", Start), ("records", Records), ("metrics", MetricState),
                  ("divergence", Divergence))


def unpacking(indent: str = "    ", law: type | None = None) -> str:
    """The statements that unpack every bundle argument by name (``pk = plant.pk``),
    one per line; ``law`` replaces :class:`LawArrays` (a loop with its own law)."""
    lines = []
    for argument, bundle in LOOP_ARGUMENTS:
        bundle = law if (law is not None and bundle is LawArrays) else bundle
        lines += [f"{indent}{field} = {argument}.{field}" for field in bundle._fields]
    return "\n".join(lines) + "\n"
