"""The bit-true integer controller inside the compiled closed loop.

:mod:`pumactl.sim.kernel` runs the whole sampled-data loop of the float laws in one
numba kernel. The fixed-point controller's law is generated per design (the
datapath's op graph, :mod:`hdl_gen.bittrue.compiled_model`), so its loop is generated too:
one module, cached on disk (:mod:`pumactl.plant.codecache`), that holds the per-member
datapath and a loop with the kernel's own argument layout. The kernel runs it as it
runs a float law (threads over the batch, the records and metrics it allocates)
through :class:`pumactl.sim.kernel.OwnLoop`, and the loop takes its per-period steps
from the kernel's own compiled pieces (``record_period``, ``measure_period``,
``first_out_of_bounds``, ``mark_diverged``), the plant's ``rk4_period`` and the input
quantisation of :mod:`hdl_gen.bittrue.compiled_model` (``quantize_code``).

Per control period and member, exactly what the Python loop does around
:meth:`hdl_gen.bittrue.model.FixedPointController.step`:

1. the measured position (with position noise) and velocity;
2. the lambda supervisor, when enabled (``pumactl.control.compiled.lambda_tuning_step``, the
   kernel's), its lambda quantised into the gain register;
3. the five inputs quantised (round half up, NaN to 0, saturate, hits counted);
4. the generated datapath on the codes (clamp counts per label accumulate, and, for
   ``hdl-ranges``, the largest magnitude before each narrowing and of each input);
5. the torque and s codes back to N m; the torque limit; the plant's RK4 period
   (``pumactl.plant.compiled.rk4_period``, the same code as the Python loop's).

Tests hold it to the Python loop bit for bit (tests/test_hdl_fixed.py).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from hdl_gen.bittrue.compiled_model import _say, numba, source
from hdl_gen.design.graph import record
from pumactl.control.marshal import per_member, tuner_constants
from pumactl.plant import codecache
from pumactl.sim.kernel.bundles import unpacking

# The loop around the datapath. Its arguments are pumactl.sim.kernel.loop._loop's bundles,
# with that loop's LawArrays replaced by this controller's FixedLawArrays.
LOOP_TEMPLATE = '''
from hdl_gen.bittrue.compiled_model import quantize_code
from pumactl.control.compiled import lambda_tuning_step
from pumactl.plant.compiled import rk4_period, rk4_scratch
from pumactl.sim.kernel.steps import (first_out_of_bounds, mark_diverged, measure_period,
                                      record_period)


def fixed_loop(t, rate, substeps, plant, law_arrays, drive, start, records, metrics,
               divergence, hf_win, hf_lo, first, last):
{unpack}    T = t.shape[0]
    hstep = 1.0 / rate / substeps
    for i in range(first, last):
        pwi = pw[0] if pw.shape[0] == 1 else pw[i]
        ri = np.int64(0) if rq.shape[1] == 1 else i
        phi, out, hb, rhs, st, stage_acc = rk4_scratch()
        q = q0[i].copy()
        v = qd0[i].copy()
        q_prev = np.zeros({joints})
        qm = np.empty({joints})
        vm = np.empty({joints})
        tau = np.empty({joints})
        s = np.empty({joints})
        e_true = np.empty({joints})
        applied = np.empty({joints})
        real = np.empty((5, {joints}))
        edot_prev = np.zeros({joints})
        tuning_state = np.zeros(1, dtype=np.int64)
        for k in range(T):
            lev = levels[level_index[k], i]
            for j in range({joints}):
                qm[j] = q[j] + lev[j] if inject == 2 else q[j]
            if lambda_tuning:
                # the supervisor's velocity: measured, or the difference of measured q
                for j in range({joints}):
                    if velocity_difference:
                        vm[j] = 0.0 if k == 0 else (qm[j] - q_prev[j]) * rate
                        q_prev[j] = qm[j]
                    else:
                        vm[j] = v[j]
                lambda_tuning_step(k, tuning_every, tuning_consts, qm, vm, rq, rqd, ri, lam,
                                   lam_min, lam_max, i, edot_prev, tuning_state)
                for j in range({joints}):  # written through the gain register, as quantize()
                    gains[lam_row, i, j] = quantize_code(lam[i, j], lam_q[0], lam_q[1],
                                                         lam_q[2])[0]
            for j in range({joints}):
                real[0, j] = qm[j]
                real[1, j] = rq[k, ri, j]
                real[2, j] = v[j]
                real[3, j] = rqd[k, ri, j]
                real[4, j] = rqdd[k, ri, j]
            for m in range(5):
                for j in range({joints}):
                    if ext_on and abs(real[m, j]) > ext_in[m, i]:
                        ext_in[m, i] = abs(real[m, j])
                    codes[m, i, j], hit = quantize_code(real[m, j], q_consts[0, m],
                                                        q_consts[1, m], q_consts[2, m])
                    if hit:
                        hits[m, i, j] += 1
            sample_member(codes, gains, states, thetas, tau_c, s_c, sat, ext, ext_on, i)
            for j in range({joints}):
                tau[j] = tau_c[i, j] * tau_lsb
                s[j] = s_c[i, j] * s_lsb
            if has_limit:
                for j in range({joints}):
                    tau[j] = min(limit[i, j], max(-limit[i, j], tau[j]))
            if record:
                record_period(i, k, q, v, tau, s, rec_q, rec_v, rec_tau, rec_s)
                if x_slots[1] >= 0:
                    for j in range({joints}):
                        sq = 0.0
                        for b in range(thetas.shape[0]):
                            for r in range(thetas.shape[3]):
                                th = thetas[b, i, j, r] * theta_lsb
                                sq += th * th
                        rec_x[x_slots[1], i, k, j] = np.sqrt(sq)
            if measure:
                measure_period(i, k, T, t, q, tau, s, rq, ri, e_true, acc, k_tail, k_after,
                               m_start, m_den, has_step, band, deadband, hf_win, hf_lo)
            if k == T - 1:
                break
            for j in range({joints}):
                applied[j] = tau[j] + lev[j] if inject == 1 else tau[j]
            rk4_period(q, v, applied, substeps, hstep, pk, pj, pwi, visc[i], coul[i],
                       cvel, friction, phi, out, hb, rhs, st, stage_acc)
            bad = first_out_of_bounds(q, v, max_q, max_qd)
            if bad >= 0:
                mark_diverged(i, k, bad, T, t, diverged_time, diverged_joint, valid, record,
                              rec_q, rec_v, rec_tau, rec_s, rec_x, measure, acc, k_tail,
                              k_after, m_start, m_den, has_step, band, deadband, hf_win, hf_lo)
                break
'''

# The compiled code the generated loop calls: numba's cache of the generated module
# does not see a change there, so the entry's name carries its hash.
_DEPENDS = ("pumactl.plant.compiled", "pumactl.control.compiled", "pumactl.sim.measure",
            "pumactl.sim.kernel.steps", "hdl_gen.bittrue.compiled_model")



def loop_source(spec) -> tuple[str, dict]:
    """The generated module's body (the member datapath and ``fixed_loop``) and layout."""
    member, layout = source(record(spec), member=True)
    text = (f"# compiled pumactl code this module calls: {codecache.sources_hash(_DEPENDS)}\n"
            "@numba.njit(cache=True, nogil=True)\n" + member
            # the bundles unpacked by name, as the kernel's loop does
            + LOOP_TEMPLATE.replace("{unpack}", unpacking("    ", law=FixedLawArrays))
            .replace("{joints}", str(spec.joints)))
    return text, layout


@functools.lru_cache(maxsize=16)
def _compile(text: str):
    fn, _cached = codecache.load(text, "fixed_loop",
                                 "@numba.njit(cache=True, nogil=True, error_model='numpy')",
                                 notice=_say, compiling="compiling the fixed-point closed loop "
                                 "(first run of this design only, about 25 s)...")
    return fn


def compile_loop(spec):
    """(compiled ``fixed_loop``, layout), or None without numba."""
    if numba is None:
        return None
    text, layout = loop_source(spec)
    return _compile(text), layout


class FixedLawArrays(NamedTuple):
    """The fixed-point law's bundle of ``fixed_loop`` (in place of the kernel's
    :class:`~pumactl.sim.kernel.bundles.LawArrays`)."""

    velocity_difference: bool
    lambda_tuning: bool
    tuning_every: int
    tuning_consts: np.ndarray
    lam: np.ndarray          # (N, n) float lambda, the tuner's working copy
    lam_min: np.ndarray
    lam_max: np.ndarray
    lam_row: int             # lambda's row in gains
    lam_q: np.ndarray        # lambda's quantisation constants
    q_consts: np.ndarray     # (3, 5) the inputs' quantisation constants
    hits: np.ndarray         # (5, N, n) input clamp counts
    codes: np.ndarray        # (5, N, n) input codes (scratch)
    gains: np.ndarray        # (G, N, n) gain codes
    states: np.ndarray
    thetas: np.ndarray
    sat: np.ndarray
    tau_c: np.ndarray
    s_c: np.ndarray
    tau_lsb: float
    s_lsb: float
    theta_lsb: float
    ext_on: bool             # record the range extremes (hdl-ranges)
    ext: np.ndarray
    ext_in: np.ndarray


def law_arguments(controller, n: int) -> FixedLawArrays:
    """The loop's law block for a reset :class:`~hdl_gen.bittrue.model.FixedPointController` of
    ``n`` members: its registers, clamp and hit counters (bound in place, so that the
    controller's ``saturation_counts()`` and registers read what the loop did), and the
    extremes' accumulators (``controller._extremes``, read back by
    :func:`store_extremes`)."""
    from hdl_gen.bittrue.compiled_model import CompiledDatapath
    from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS

    spec = controller.spec
    dp = controller.datapath
    lay = controller._loop_layout
    # the register stacks, bound into the datapath's registers and counters; the
    # per-sample function itself is not needed (nor compiled) for the loop
    compiled = CompiledDatapath(dp, None, lay)
    compiled._bind()
    controller._bind_hits()  # the input hit counters (5, N, n)
    nj = spec.joints
    gains = np.zeros((len(lay["gains"]), n, nj), np.int64)
    for k, name in enumerate(lay["gains"]):
        gains[k] = dp.gains[name]
    fmts = [spec.formats[INPUT_FORMATS[name]] for name in INPUTS]
    q_consts = np.array([[2.0**f.frac for f in fmts], [float(f.lo_int) for f in fmts],
                         [float(f.hi_int) for f in fmts]])
    tuner = controller.tuner
    lam_fmt = spec.gain_formats["lambda"]
    lam_q = np.array([2.0**lam_fmt.frac, float(lam_fmt.lo_int), float(lam_fmt.hi_int)])
    full = np.ones((n, nj))
    if tuner is None:
        tuning = (False, 1, np.zeros(4), full.copy(), full, full)
    else:
        tuning = (True, int(tuner.every), tuner_constants(tuner),
                  per_member(tuner.lambda0, n).copy(), per_member(tuner.lambda_min, n),
                  per_member(tuner.lambda_max, n))
    lam_row = lay["gains"].index("lambda") if "lambda" in lay["gains"] else 0
    recording = dp.extremes is not None
    ext, ext_in = np.zeros((max(len(lay["labels"]), 1), n)), np.zeros((5, n))
    controller._extremes = (ext, ext_in) if recording else None
    return FixedLawArrays(
        spec.velocity == "difference", *tuning, lam_row, lam_q, q_consts, controller._hits,
        np.zeros((5, n, nj), np.int64), gains, compiled._states, compiled._thetas,
        compiled._sat, np.zeros((n, nj), np.int64), np.zeros((n, nj), np.int64),
        spec.formats["tau"].lsb, spec.formats["s"].lsb,
        spec.formats["theta"].lsb if "theta" in spec.formats else 1.0,  # (a law without rules)
        recording, ext, ext_in)


def store_extremes(controller) -> None:
    """Fold the loop's extremes into ``datapath.extremes`` as the numpy model records
    them: label -> (format, largest |value| over the batch), inputs as ``<name>.in``."""
    from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS
    from hdl_gen.design.fixed import fold_extreme

    if controller._extremes is None:
        return
    ext, ext_in = controller._extremes
    dp, lay = controller.datapath, controller._loop_layout
    for k, label in enumerate(lay["labels"]):
        fold_extreme(dp.extremes, label, lay["formats"][k], float(ext[k].max()))
    for k, name in enumerate(INPUTS):
        fold_extreme(dp.extremes, f"{name}.in", controller.spec.formats[INPUT_FORMATS[name]],
              float(ext_in[k].max()))
    controller._extremes = None

