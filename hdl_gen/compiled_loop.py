"""The bit-true integer controller inside the compiled closed loop.

:mod:`pumactl.sim.kernel` runs the whole sampled-data loop of the float laws in one
numba kernel. The fixed-point controller's law is generated per design (the
datapath's op graph, :mod:`hdl_gen.compiled_model`), so its loop is generated too:
one module, cached on disk (:mod:`hdl_gen.codecache`), that holds the per-member
datapath and a loop with the kernel's own argument layout. The kernel then does
everything else as it does for a float law (threads over the batch, records,
metrics, divergence) through :class:`pumactl.sim.kernel.OwnLoop`.

Per control period and member, exactly what the Python loop does around
:meth:`hdl_gen.model.FixedPointController.step`:

1. the measured position (with position noise) and velocity;
2. the lambda supervisor, when enabled (``pumactl.control.compiled.tune_step``, the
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
import hashlib
from pathlib import Path

import numpy as np

from hdl_gen import codecache
from hdl_gen.compiled_model import _say, numba, source
from hdl_gen.graph import record

# The loop around the datapath. Its arguments follow pumactl.sim.kernel._loop's, with
# that loop's law block replaced by this controller's (velocity_difference ... s_lsb).
LOOP = '''
from pumactl.control.compiled import tune_step
from pumactl.plant.compiled import rk4_period
from pumactl.sim.measure import accumulate


def fixed_loop(t, rate, substeps, pk, pj, pw, visc, coul, cvel, friction,
               velocity_difference, tune, tune_every, tune_consts, lam, lam_min, lam_max,
               lam_row, lam_q, q_consts, hits, codes, gains, states, thetas, sat, tau_c,
               s_c, tau_lsb, s_lsb, theta_lsb, ext_on, ext, ext_in,
               rq, rqd, rqdd, levels, level_index, inject, limit, has_limit,
               max_q, max_qd, q0, qd0, record, rec_q, rec_v, rec_tau, rec_s, rec_x, x_slots,
               measure, acc, k_tail, k_after, m_start, m_den, has_step, band, deadband,
               hf_win, hf_lo, diverged_time, diverged_joint, valid, first, last):
    T = t.shape[0]
    hstep = 1.0 / rate / substeps
    nan3 = np.full(3, np.nan)
    for i in range(first, last):
        pwi = pw[0] if pw.shape[0] == 1 else pw[i]
        ri = np.int64(0) if rq.shape[1] == 1 else i
        phi = np.empty(16)
        out = np.empty(39)
        hb = np.empty(3)
        rhs = np.empty(3)
        st = np.empty((4, 2, 3))
        stage_acc = np.empty((4, 3))
        q = q0[i].copy()
        v = qd0[i].copy()
        q_prev = np.zeros(3)
        qm = np.empty(3)
        vm = np.empty(3)
        tau = np.empty(3)
        s = np.empty(3)
        e_true = np.empty(3)
        applied = np.empty(3)
        real = np.empty((5, 3))
        edot_prev = np.zeros(3)
        tune_state = np.zeros(1, dtype=np.int64)
        for k in range(T):
            lev = levels[level_index[k], i]
            for j in range(3):
                qm[j] = q[j] + lev[j] if inject == 2 else q[j]
            if tune:
                # the supervisor's velocity: measured, or the difference of measured q
                for j in range(3):
                    if velocity_difference:
                        vm[j] = 0.0 if k == 0 else (qm[j] - q_prev[j]) * rate
                        q_prev[j] = qm[j]
                    else:
                        vm[j] = v[j]
                tune_step(k, tune_every, tune_consts, qm, vm, rq, rqd, ri, lam, lam_min,
                          lam_max, i, edot_prev, tune_state)
                for j in range(3):  # written through the gain register, as quantize()
                    c = np.floor(lam[i, j] * lam_q[0] + 0.5)
                    if c != c:
                        c = 0.0
                    gains[lam_row, i, j] = np.int64(min(max(c, lam_q[1]), lam_q[2]))
            for j in range(3):
                real[0, j] = qm[j]
                real[1, j] = rq[k, ri, j]
                real[2, j] = v[j]
                real[3, j] = rqd[k, ri, j]
                real[4, j] = rqdd[k, ri, j]
            for m in range(5):
                for j in range(3):
                    if ext_on and abs(real[m, j]) > ext_in[m, i]:
                        ext_in[m, i] = abs(real[m, j])
                    x = np.floor(real[m, j] * q_consts[0, m] + 0.5)
                    if x != x:
                        x = 0.0
                    c = min(max(x, q_consts[1, m]), q_consts[2, m])
                    if c != x:
                        hits[m, i, j] += 1
                    codes[m, i, j] = np.int64(c)
            sample_member(codes, gains, states, thetas, tau_c, s_c, sat, ext, ext_on, i)
            for j in range(3):
                tau[j] = tau_c[i, j] * tau_lsb
                s[j] = s_c[i, j] * s_lsb
            if has_limit:
                for j in range(3):
                    tau[j] = min(limit[i, j], max(-limit[i, j], tau[j]))
            if record:
                for j in range(3):
                    rec_q[i, k, j] = q[j]
                    rec_v[i, k, j] = v[j]
                    rec_tau[i, k, j] = tau[j]
                    rec_s[i, k, j] = s[j]
                if x_slots[1] >= 0:
                    for j in range(3):
                        sq = 0.0
                        for b in range(thetas.shape[0]):
                            for r in range(thetas.shape[3]):
                                th = thetas[b, i, j, r] * theta_lsb
                                sq += th * th
                        rec_x[x_slots[1], i, k, j] = np.sqrt(sq)
            if measure:
                for j in range(3):
                    e_true[j] = q[j] - rq[k, ri, j]
                accumulate(acc[i], k, T, t[k], e_true, q, tau, s, k_tail, k_after,
                           m_start[i], m_den[i], has_step, band, deadband)
                if k >= k_after:
                    for j in range(3):
                        hf_win[i - hf_lo, j, k - k_after] = tau[j]
            if k == T - 1:
                break
            for j in range(3):
                applied[j] = tau[j] + lev[j] if inject == 1 else tau[j]
            rk4_period(q, v, applied, substeps, hstep, pk, pj, pwi, visc[i], coul[i],
                       cvel, friction, phi, out, hb, rhs, st, stage_acc)
            bad = -1
            for j in range(3):
                if bad < 0 and not (abs(q[j]) <= max_q):
                    bad = j
            for j in range(3):
                if bad < 0 and not (abs(v[j]) <= max_qd):
                    bad = j
            if bad >= 0:
                diverged_time[i] = t[k + 1]
                diverged_joint[i] = bad + 1
                valid[i] = k + 1
                for kk2 in range(k + 1, T):  # nothing is recorded past a divergence
                    if record:
                        for j in range(3):
                            rec_q[i, kk2, j] = np.nan
                            rec_v[i, kk2, j] = np.nan
                            rec_tau[i, kk2, j] = np.nan
                            rec_s[i, kk2, j] = np.nan
                        for x in range(rec_x.shape[0]):
                            for j in range(3):
                                rec_x[x, i, kk2, j] = np.nan
                    if measure:
                        accumulate(acc[i], kk2, T, t[kk2], nan3, nan3, nan3, nan3,
                                   k_tail, k_after, m_start[i], m_den[i], has_step,
                                   band, deadband)
                        if kk2 >= k_after:
                            for j in range(3):
                                hf_win[i - hf_lo, j, kk2 - k_after] = np.nan
                break
'''

# The compiled pumactl code the generated loop calls: numba's cache of the generated
# module does not see a change there, so the entry's name carries its hash.
_DEPENDS = ("plant/compiled.py", "control/compiled.py", "sim/measure.py")


@functools.cache
def _depends_hash() -> str:
    import pumactl

    root = Path(pumactl.__file__).parent
    digest = hashlib.sha256()
    for name in _DEPENDS:
        digest.update((root / name).read_bytes())
    return digest.hexdigest()[:16]


def loop_source(spec) -> tuple[str, dict]:
    """The generated module's body (the member datapath and ``fixed_loop``) and layout."""
    member, layout = source(record(spec), member=True)
    text = (f"# compiled pumactl code this module calls: {_depends_hash()}\n"
            "@numba.njit(cache=True, nogil=True)\n" + member + LOOP)
    return text, layout


@functools.lru_cache(maxsize=16)
def _compile(text: str):
    fn, _cached = codecache.load(text, "fixed_loop",
                                 "@numba.njit(cache=True, nogil=True, error_model='numpy')",
                                 notice=_say)
    return fn


def compile_loop(spec):
    """(compiled ``fixed_loop``, layout), or None without numba."""
    if numba is None:
        return None
    text, layout = loop_source(spec)
    return _compile(text), layout


def law_arguments(controller, n: int) -> tuple:
    """The loop's law block for a reset :class:`~hdl_gen.model.FixedPointController` of
    ``n`` members: its registers, clamp and hit counters (bound in place, so that the
    controller's ``saturation_counts()`` and registers read what the loop did), and the
    extremes' accumulators (``controller._extremes``, read back by
    :func:`store_extremes`)."""
    from hdl_gen.compiled_model import CompiledDatapath
    from hdl_gen.model import INPUT_FORMATS, INPUTS

    spec = controller.spec
    dp = controller.datapath
    lay = controller._loop_layout
    # the register stacks, bound into the datapath's registers and counters; the
    # per-sample function itself is not needed (nor compiled) for the loop
    compiled = CompiledDatapath(dp, None, lay)
    compiled._bind()
    controller._bind_hits()  # the input hit counters (5, N, 3)
    gains = np.zeros((len(lay["gains"]), n, 3), np.int64)
    for k, name in enumerate(lay["gains"]):
        gains[k] = dp.gains[name]
    fmts = [spec.formats[INPUT_FORMATS[name]] for name in INPUTS]
    q_consts = np.array([[2.0**f.frac for f in fmts], [float(f.lo_int) for f in fmts],
                         [float(f.hi_int) for f in fmts]])
    tuner = controller.tuner
    lam_fmt = spec.gain_formats["lambda"]
    lam_q = np.array([2.0**lam_fmt.frac, float(lam_fmt.lo_int), float(lam_fmt.hi_int)])
    full = np.ones((n, 3))
    if tuner is None:
        tuning = (False, 1, np.zeros(4), full.copy(), full, full)
    else:
        tuning = (True, int(tuner.every),
                  np.array([tuner.r_min, tuner.alpha_min, tuner.alpha_max, tuner.eps]),
                  np.ascontiguousarray(np.broadcast_to(tuner.lambda0, (n, 3)), float).copy(),
                  np.ascontiguousarray(np.broadcast_to(tuner.lambda_min, (n, 3)), float),
                  np.ascontiguousarray(np.broadcast_to(tuner.lambda_max, (n, 3)), float))
    lam_row = lay["gains"].index("lambda") if "lambda" in lay["gains"] else 0
    recording = dp.extremes is not None
    ext, ext_in = np.zeros((max(len(lay["labels"]), 1), n)), np.zeros((5, n))
    controller._extremes = (ext, ext_in) if recording else None
    return (spec.velocity == "difference", *tuning, lam_row, lam_q, q_consts,
            controller._hits, np.zeros((5, n, 3), np.int64), gains, compiled._states,
            compiled._thetas, compiled._sat, np.zeros((n, 3), np.int64),
            np.zeros((n, 3), np.int64), spec.formats["tau"].lsb, spec.formats["s"].lsb,
            spec.formats["theta"].lsb, recording, ext, ext_in)


def store_extremes(controller) -> None:
    """Fold the loop's extremes into ``datapath.extremes`` as the numpy model records
    them: label -> (format, largest |value| over the batch), inputs as ``<name>.in``."""
    from hdl_gen.model import INPUT_FORMATS, INPUTS

    if getattr(controller, "_extremes", None) is None:
        return
    ext, ext_in = controller._extremes
    dp, lay = controller.datapath, controller._loop_layout
    for k, label in enumerate(lay["labels"]):
        _fold(dp.extremes, label, lay["formats"][k], float(ext[k].max()))
    for k, name in enumerate(INPUTS):
        _fold(dp.extremes, f"{name}.in", controller.spec.formats[INPUT_FORMATS[name]],
              float(ext_in[k].max()))
    controller._extremes = None


def _fold(extremes: dict, key: str, fmt, top: float) -> None:
    old = extremes.get(key)
    extremes[key] = (fmt, top if old is None else max(old[1], top))
