"""A control law for the compiled kernel, as a value.

The compiled closed loop (:mod:`pumactl.sim.kernel`) runs a block of W runs in SIMD
lanes: every array carries the lane axis last. A law for it is three numba functions
and a description of what they read:

``init(W, ints, reals) -> state``
    The law's own state for a block of ``W`` lanes, freshly zeroed: a tuple of arrays
    (the fuzzy SMC's consequents, a super-twisting integrator, scratch). Called at the
    start of every block, so a run's state never depends on its block.
``step(k, qm, vm, ref, gains, out, state, ints, reals, tau, s)``
    One control period of every lane. ``k`` is the sample (0 at the block's first),
    ``qm`` and ``vm`` (n, W) the measured position and velocity (after the velocity
    source), ``ref`` (3, n, W) the reference position, velocity and acceleration,
    ``gains`` (G, n, W) the law's gains in the order of :attr:`LaneLaw.gains` (lambda
    already tuned, when the law is), ``out`` (39, W) the controller model's terms at
    ``qm`` (:func:`pumactl.plant.lanes.terms_lanes`, only when the law asks for the
    model), ``ints`` and ``reals`` the law's constants. Writes the torque ``tau`` and the
    sliding variable ``s`` (n, W).
``record(state, gains, l, values)``
    The law's recorded signals (:attr:`LaneLaw.signals`) of lane ``l``, written to
    ``values`` (X, n); :func:`no_signals` for none.

The functions must be ``numba.njit(cache=True)`` at a module's top level (the kernel's
loop is generated per law and imports them by name), and keep a run's bits independent
of its lane: the same operations in the same order in every lane, no fast-math.

Tests hold a lane law to its controller's numpy ``law`` through the same closed loop
(``tests/test_kernel.py``; a plugin's with :func:`pumactl.testing.assert_kernel_matches`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pumactl.plant.compiled import numba

if numba is not None:
    from numba import njit

    @njit(cache=True, nogil=True, error_model="numpy")
    def no_signals(state, gains, l, values):
        """The ``record`` of a law that records no signal of its own."""
        return


@dataclass(frozen=True)
class LaneLaw:
    """A law the compiled kernel runs: its functions and what they read.

    Attributes
    ----------
    name : str
        Shown in messages and in the generated loop's name.
    init, step, record : numba dispatchers
        The lane functions of the module docstring.
    gains : tuple of str
        The names of the gain rows ``step`` reads, in order; each a (N, n) array of the
        controller's :class:`KernelLaw` params. A law with lambda tuning has
        ``"lambda"`` among them: the tuner rewrites that row in place.
    signals : tuple of str
        What ``record`` writes, in order (e.g. ``("F", "theta_norm")``).
    """

    name: str
    init: Any
    step: Any
    record: Any = None
    gains: tuple[str, ...] = ()
    signals: tuple[str, ...] = ()

    def functions(self) -> dict[str, Any]:
        """The lane functions by role (``record`` defaulted to :func:`no_signals`)."""
        return {"init": self.init, "step": self.step,
                "record": self.record if self.record is not None else no_signals}


class KernelLaw:
    """A controller's law as the compiled loop runs it: the :class:`LaneLaw` and this
    controller's values for it.

    Parameters
    ----------
    law : LaneLaw
    params : mapping of str to array
        Each name of ``law.gains`` -> its value, a scalar, (n,) or (N, n).
    tuner : LambdaTuner or None
        The law's lambda tuning (the kernel runs its update on the ``"lambda"`` row).
    ints, reals : array_like
        The law's constants (int64 and float64), as its functions read them.
    model : bool
        Whether ``step`` reads the controller model's terms (the loop computes them).

    A controller returns one from ``kernel_law()`` only when the compiled law is exactly
    its ``law``; otherwise None, and the numpy loop runs it.
    """

    def __init__(self, law: LaneLaw, params: dict[str, Any], *, tuner: Any = None,
                 ints: Any = (), reals: Any = (), model: bool = True) -> None:
        missing = [g for g in law.gains if g not in params]
        if missing:
            raise ValueError(f"lane law {law.name!r} needs the gains {missing}")
        if tuner is not None and "lambda" not in law.gains:
            raise ValueError(f"lane law {law.name!r} has no 'lambda' row for its tuner")
        self.law = law
        self.params = dict(params)
        self.tuner = tuner
        self.ints = np.array(ints, dtype=np.int64).reshape(-1)
        self.reals = np.array(reals, dtype=float).reshape(-1)
        self.model = bool(model)

    @property
    def signals(self) -> tuple[str, ...]:
        """The recorded signals, in the loop's order: the law's, then the tuned lambda."""
        return self.law.signals + (("lambda",) if self.tuner is not None else ())
