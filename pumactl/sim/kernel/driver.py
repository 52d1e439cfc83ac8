"""The host side of the compiled loop: the bundles built from the simulation's
objects, the batch cut into blocks that threads take as they come free, the result."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pumactl.control.marshal import kernel_parameters, per_member
from pumactl.plant.compiled import kernel_array, sparse
from pumactl.plant.lanes import LANES, MIN_LANES
from pumactl.sim import measure as measure_
from pumactl.sim.kernel.bundles import (
    Divergence,
    Drive,
    LawArrays,
    MetricState,
    PlantArrays,
    Records,
    Start,
)
from pumactl.sim.kernel.loop import loop_for
from pumactl.sim.measure import MetricSetup
from pumactl.sim.result import SimResult, sample_times

INJECT = {"none": 0, "torque": 1, "position": 2}


@dataclass(frozen=True)
class OwnLoop:
    """A controller's own compiled loop, for a law the kernel's dispatch does not hold
    (the FPGA plugin's bit-true integer datapath, generated per design).

    ``loop`` takes the kernel loop's arguments with :class:`LawArrays` replaced by
    ``prepare(n)``'s own bundle; it records ``signals`` (a subset of ``F``,
    ``theta_norm``, ``lambda``) in the kernel's slots; ``finish()`` hands what the loop
    accumulated back to the controller.
    """

    loop: Callable
    prepare: Callable[[int], tuple]
    signals: tuple[str, ...] = ()
    finish: Callable[[], None] | None = None  # called once the batch has run


def simulate_compiled(plant, controller, reference, disturbance, settings, q0, qd0,
                      torque_limit, threads: int = 0, *, keep_series: bool = True,
                      metrics: MetricSetup | None = None, own=None):
    """Run the loop in the kernel; the arguments and result are those of ``simulate``
    (``threads``: kernel threads over the batch, 0 for one per core; ``keep_series``:
    write the time series; ``metrics``: accumulate the metrics while running).

    ``own``: a controller's own compiled loop (:class:`OwnLoop`) instead of the kernel's
    law dispatch; the sampling, plant, records, metrics and divergence are this
    function's either way."""
    t = sample_times(settings.duration, controller.rate)
    T = len(t)
    q0 = np.ascontiguousarray(np.array(q0, dtype=float, ndmin=2))
    qd0 = np.ascontiguousarray(np.array(qd0, dtype=float, ndmin=2))
    n = q0.shape[0]

    def ref(x) -> np.ndarray:
        return np.ascontiguousarray(x if x.ndim == 3 else x[:, None, :])

    if own is None:
        law = controller.kernel_law()
        kp = kernel_parameters(law, n)
        mk, mj, mw = sparse(controller.model.coefficients)
        loop = loop_for(law.law)
        lambda_tuning, every, consts, lam_row = kp["tuning"]
        law_args = LawArrays(mk, mj, mw, law.model, kp["gains"],
                             controller.velocity == "difference", lambda_tuning, every,
                             consts, lam_row, law.ints, law.reals, len(law.law.signals))
        signals = law.signals
    else:
        loop, law_args, signals = own.loop, own.prepare(n), own.signals
    pk, pj, pw = sparse(plant.coefficients)
    slots = np.array([signals.index(x) if x in signals else -1
                      for x in ("F", "theta_norm", "lambda")], dtype=np.int64)
    shape = (n, T, 3) if keep_series else (1, 1, 3)
    rec = [np.empty(shape) for _ in range(4)]  # the kernel writes every entry
    rec_x = np.empty((len(signals),) + shape)
    limit = per_member(torque_limit if torque_limit is not None else np.inf, n)
    measure = metrics is not None
    if measure:
        acc = measure_.start_accumulators(n)
        m_args = (acc, metrics.k_tail, metrics.k_after, metrics.start, metrics.denominator,
                  metrics.has_step, float(metrics.band), float(metrics.deadband))
        window = T - metrics.k_after
        hf = np.full((n, 3), np.nan)
    else:
        acc = np.zeros((1, 3, measure_.SLOTS))
        m_args = (acc, T, T, np.zeros((1, 3)), np.ones((1, 3)), False, 0.0, 0.0)
        window = 0
    diverged_time = np.full(n, np.nan)
    diverged_joint = np.zeros(n, dtype=np.int64)
    valid = np.full(n, T, dtype=np.int64)
    bundles = (
        PlantArrays(pk, pj, pw, per_member(plant.viscous, n), per_member(plant.coulomb, n),
                    float(plant.coulomb_velocity), bool(plant.has_friction)),
        law_args,
        Drive(ref(reference.q), ref(reference.qd), ref(reference.qdd),
              np.ascontiguousarray(disturbance.levels), disturbance.index.astype(np.int64),
              INJECT[disturbance.inject], limit, torque_limit is not None),
        Start(float(settings.max_abs_q), float(settings.max_abs_qd), q0, qd0),
        Records(keep_series, *rec, rec_x, slots),
        MetricState(measure, *m_args),
        Divergence(diverged_time, diverged_joint, valid))
    # one type per argument, so one compilation
    args = (t, float(controller.rate), int(settings.substeps),
            *(type(b)(*(kernel_array(a) for a in b)) for b in bundles))
    threads = max(1, min(threads or os.cpu_count() or 1, n))
    # Runs go in blocks that the threads take as they come free (a noisy core does not
    # hold the other up). A block is the runs one pass of the loop advances in lanes:
    # up to LANES, and no more than a thread's share, so that every thread has work. It
    # holds its runs' torque windows for the HF metric: fewer runs when their windows
    # and the spectrum's temporaries (~6 windows) would pass sim.max_memory_mb over all
    # threads.
    block = max(1, min(LANES, -(-n // threads)))
    if measure:
        fits = int(settings.max_memory_mb * 2**20 // max(6 * 3 * 8 * window * threads, 1))
        block = max(1, min(block, fits))
    dt = t[1] - t[0]

    def run_block(lo: int, hi: int) -> None:
        # time-major: 32 runs in lanes writing 96 separate rows each period ran out of
        # prefetch streams and TLB entries (the metrics cost twice as much)
        hf_win = np.empty((max(window, 1), hi - lo, 3) if measure else (1, 1, 3))
        if own is not None:
            loop(*args, hf_win, lo, lo, hi)
        else:  # the block in lanes, or run by run when too few to pay for lanes
            loop(*args, hf_win, lo, lo, hi, hi - lo if hi - lo >= MIN_LANES else 1)
        for a in range(lo, hi, measure_.HF_SPECTRA) if measure else ():
            b = min(hi, a + measure_.HF_SPECTRA)
            runs = np.ascontiguousarray(hf_win[:window, a - lo:b - lo].transpose(1, 2, 0))
            hf[a:b] = measure_.hf_torque_rms(runs, dt, metrics.cutoff)

    blocks = [(lo, min(n, lo + block)) for lo in range(0, n, block)]
    if threads == 1:
        for lo, hi in blocks:
            run_block(lo, hi)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            for future in [pool.submit(run_block, lo, hi) for lo, hi in blocks]:
                future.result()
    if own is not None and own.finish is not None:
        own.finish()
    status = np.where(np.isnan(diverged_time), "ok", "diverged")
    measured = (acc, hf) if measure else None
    if not keep_series:
        return SimResult(t, None, None, reference.q, reference.qd, None, None, None,
                         disturbance.inject, status, diverged_time, diverged_joint.astype(int),
                         valid.astype(int), {}, measured)
    # SimResult is time-major: (T, N, 3) views of the member-major records
    rec_q, rec_v, rec_tau, rec_s = (np.swapaxes(r, 0, 1) for r in rec)
    extras = {name: np.swapaxes(rec_x[x], 0, 1) for x, name in enumerate(signals)}
    dist = disturbance.at_samples()
    for i in np.nonzero(valid < T)[0]:
        dist[valid[i]:, i] = np.nan  # as the records: nothing past a divergence
    return SimResult(t, rec_q, rec_v, reference.q, reference.qd, rec_tau, rec_s, dist,
                     disturbance.inject, status, diverged_time, diverged_joint.astype(int),
                     valid.astype(int), extras, measured)
