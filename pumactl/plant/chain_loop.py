"""The compiled chain the loop holds: the arm's dynamics generated as straight-line code
for its geometry (:mod:`pumactl.plant.chain_codegen`), compiled once and cached on disk,
run over a batch in blocks of SIMD lanes, one chunk of the batch per thread.

The forward dynamics is Featherstone's articulated-body algorithm (RBDA Table 7.1),
O(n); the laws' model term and the gravity the recursive Newton-Euler algorithm. The
numpy chain (:mod:`pumactl.plant.chain`: RNEA, the inertia by columns and a Cholesky
solve) is their check (``tests/test_chain.py``).
"""

from __future__ import annotations

import functools
import os
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from pumactl.plant import chain_codegen, chain_module
from pumactl.plant.chain import Chain
from pumactl.plant.compiled import available, kernel_array

__all__ = ["CompiledChain", "available"]

class CompiledChain:
    """A :class:`~pumactl.plant.chain.Chain` whose hot paths (``accel2``,
    ``model_torque``, ``gravity2``, the RK4 period) run in the arm's generated code;
    everything else is the numpy chain's."""

    def __init__(self, chain, *, friction: bool = True, threads: int = 0) -> None:
        """``chain``: one arm, or a list of one per member (a batch's drawn arms, all of
        one geometry); ``threads`` the chunks a batch is cut into (0: one per core).

        Raises
        ------
        ValueError
            Members whose geometry (joints, axes, frames) differs: the code is one
            arm's.
        """
        chains = [chain] if isinstance(chain, Chain) else list(chain)
        self.chain = chains[0]
        self.chains = chains
        self.n = self.chain.n
        geo = chain_codegen.geometry(self.chain)
        if any(chain_codegen.geometry(c) != geo for c in chains[1:]):
            raise ValueError("a compiled batch of arms must share one geometry")
        self.code = generated(geo)
        self.parm, self.farm = lane_inputs(chains, friction=friction)
        self.friction = bool(friction)
        self.cvel = float(self.chain.coulomb_velocity)
        self.workers = threads or os.cpu_count() or 1
        self._pool = _pool(self.workers) if self.workers > 1 else None

    def _chunks(self, N: int, body) -> None:
        """``body(lo, hi)`` for each chunk of members, one per thread (the compiled
        bodies release the GIL), or all at once."""
        jobs = _jobs(N, self.workers)
        if self._pool is None or len(jobs) == 1:
            body(0, N)
        else:
            list(self._pool.map(lambda c: body(*c), jobs))

    def __getattr__(self, name):  # inertia, coriolis, energy, describe, ...
        return getattr(self.chain, name)

    def accel2(self, q, qd, tau):
        q, qd, tau = _f(q), _f(qd), _f(tau)
        out = np.empty_like(q)
        self._chunks(q.shape[0], lambda lo, hi: self.code.accel_chunk(
            q[lo:hi], qd[lo:hi], tau[lo:hi], self.parm, self.farm, self.cvel,
            self.friction, lo, out[lo:hi]))
        return out

    def model_torque(self, q, qd, qd_r, qdd_r):
        N, n = q.shape
        q, qd = _f(q), _f(np.broadcast_to(qd, q.shape))
        qd_r, qdd_r = _f(np.broadcast_to(qd_r, (N, n))), _f(np.broadcast_to(qdd_r, (N, n)))
        out = np.empty((N, n))
        self._chunks(N, lambda lo, hi: self.code.model_chunk(
            q[lo:hi], qd[lo:hi], qd_r[lo:hi], qdd_r[lo:hi], self.parm, lo, out[lo:hi]))
        return out

    def gravity2(self, q):
        q = _f(q)
        out = np.empty_like(q)
        self._chunks(q.shape[0], lambda lo, hi: self.code.gravity_chunk(
            q[lo:hi], self.parm, lo, out[lo:hi]))
        return out

    def rk4_stepper(self, period: float, substeps: int):
        """``advance(t0, q, v, tau)`` over one control period for a batch (N, n), the
        members cut into one chunk per thread."""
        h = period / substeps

        def advance(_t0, q, v, tau):
            q, v, tau = _f(q), _f(v), _f(tau)
            qo, vo = np.empty_like(q), np.empty_like(v)
            self._chunks(q.shape[0], lambda lo, hi: self.code.rk4_chunk(
                q[lo:hi], v[lo:hi], tau[lo:hi], h, substeps, self.parm, self.farm,
                self.cvel, self.friction, lo, qo[lo:hi], vo[lo:hi]))
            return qo, vo

        return advance


def lane_inputs(chains: list[Chain], *, friction: bool = True) -> tuple[np.ndarray,
                                                                       np.ndarray]:
    """The generated code's arm inputs, a row per member: ``Parm`` (M, PER_JOINT n) per
    joint its mass, first moment m c (body frame), the six entries of its rotational
    inertia about the body's origin and its armature; ``Farm`` (M, 3, n) the viscous
    coefficient and the forward and backward Coulomb levels (zero without
    ``friction``: a controller's model)."""
    g = chain_codegen
    n = chains[0].n
    P = np.empty((len(chains), n, g.PER_JOINT))
    F = np.zeros((len(chains), 3, n))
    upper = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    for m, chain in enumerate(chains):
        for i, joint in enumerate(chain.joints):
            b, c = joint.body, joint.body.com
            # the inertia about the body's origin: Ic + m (|c|^2 1 - c c^T)
            about_origin = b.inertia + b.mass * (c @ c * np.eye(3) - np.outer(c, c))
            P[m, i, g.MASS] = b.mass
            P[m, i, g.H0:g.H0 + 3] = b.mass * c
            for col, (x, y) in zip((g.IXX, g.IXY, g.IXZ, g.IYY, g.IYZ, g.IZZ), upper,
                                   strict=True):
                P[m, i, col] = about_origin[x, y]
        f = chain.friction
        P[m, :, g.ARMATURE] = f.armature
        if friction:
            F[m] = (f.viscous, f.coulomb_forward, f.coulomb_backward)
    return np.ascontiguousarray(P.reshape(len(chains), -1)), F


# What the generated module calls: numba's cache of the module does not see a change
# there, so its text carries their hash.
_DEPENDS = ("pumactl.plant.lanes", "pumactl.plant.trig")


class _Generated:
    """The compiled functions of one geometry's generated module."""

    def __init__(self, entry) -> None:
        scope = entry.py_func.__globals__
        self.rk4_chunk = entry
        self.accel_chunk = scope["accel_chunk"]
        self.model_chunk = scope["model_chunk"]
        self.gravity_chunk = scope["gravity_chunk"]


@functools.cache
def generated(geo: tuple) -> _Generated:
    """The arm's dynamics for geometry ``geo`` (:func:`chain_codegen.geometry`),
    generated and compiled through the disk cache (:mod:`pumactl.plant.codecache`):
    the first process pays the compilation, the next ones load it."""
    from pumactl.plant import codecache

    calls = codecache.sources_hash(_DEPENDS)
    text = (f"# compiled pumactl code this module calls: {calls}\n"
            + chain_module.module_source(geo))
    entry, _cached = codecache.load(
        text, "rk4_chunk", chain_module.DECORATOR, notice=_say,
        compiling=f"compiling this arm's dynamics ({len(geo)} joints; first run of this "
                  "arm only, 10 to 20 s)...")
    return _Generated(entry)


def _say(line: str) -> None:
    """The compile notice, on stderr, from the main process only (a pool's workers
    would repeat it)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        print(line, file=sys.stderr, flush=True)


@functools.cache
def _jobs(N: int, workers: int) -> tuple[tuple[int, int], ...]:
    """A batch of ``N`` cut into one (lo, hi) chunk per worker, computed once per size
    (the loop asks twice a control period)."""
    cuts = np.linspace(0, N, min(workers, N) + 1).astype(int)
    return tuple((int(lo), int(hi)) for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)
                 if hi > lo)


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    """One thread pool per worker count for the process: every batch's plant and model
    share it (a sweep builds a chain per batch)."""
    return ThreadPoolExecutor(workers)


def _f(x) -> np.ndarray:
    """``x`` as the generated code takes it: float, writable and C-contiguous."""
    return kernel_array(np.asarray(x, dtype=np.float64))
