"""The lane loop: every batch member's whole sampled-data loop in compiled code,
members in blocks of SIMD lanes, specialised per control law.

:func:`lane_loop` is the template, written once: it calls the law through three names,
``law_init``, ``law_step`` and ``law_record`` (:mod:`pumactl.control.lane_law`).
:func:`loop_for` compiles it for one :class:`~pumactl.control.lane_law.LaneLaw`: a
generated module (its text is this function's source, with the law's functions imported
under those names) compiled through the disk cache (:mod:`pumactl.plant.codecache`), so
a law costs one compilation per machine, and its loop is as fast as a hand-written one
(the law inlined, no dispatch). numba cannot cache a function that takes another
compiled function as an argument or closes over one: that is why the loop is text.
"""

from __future__ import annotations

import builtins
import dis
import functools
import inspect
import sys

import numpy as np  # noqa: F401 - the template's, in the generated module

from pumactl.plant import codecache
from pumactl.plant.compiled import numba

if numba is not None:  # what the template calls besides the law
    from pumactl.control.lanes import (
        REF_Q,
        gather_gains,
        gather_reference,
        lambda_tuning_lanes,
    )
    from pumactl.plant.compiled import rk4_period, rk4_scratch, terms
    from pumactl.plant.lanes import lane_scratch, rk4_period_lanes, terms_lanes
    from pumactl.sim.kernel.steps import (
        any_out_of_bounds,
        first_out_of_bounds,
        flush_lane,
        mark_diverged,
        record_lane,
    )
    from pumactl.sim.measure import accumulate_lanes

# bound to a law's functions in the generated module (pumactl.control.lane_law)
LAW_NAMES = ("law_init", "law_step", "law_record")
law_init = law_step = law_record = None
DECORATOR = "@numba.njit(cache=True, nogil=True, error_model='numpy')"


def lane_loop(t, rate, substeps, plant, law_arrays, drive, start, records, metrics, divergence,
              hf_win, hf_lo, first, last, lanes):
    """Members first..last-1 under one law; threads run disjoint ranges (the GIL is
    released). The template of every law's loop: :func:`loop_for` compiles it with
    ``law_init``, ``law_step`` and ``law_record`` bound to a law's functions.

    The bundles are :class:`PlantArrays`, :class:`LawArrays`, :class:`Drive`,
    :class:`Start`, :class:`Records`, :class:`MetricState` and :class:`Divergence`.
    A block gathers its lanes' gains, lambda included (the tuner rewrites the lanes'
    copy, never ``lam``); ``record`` says whether to write the series (else they are
    (1, 1, 3) dummies); ``measure`` whether to fold every sample into ``acc``
    (N, 3, SLOTS) and keep the post-transient torque in ``hf_win`` (columns
    ``i - hf_lo``).

    Members go in blocks of ``lanes`` (:mod:`pumactl.plant.lanes`), and each period
    runs in lanes: the block's measured states; the law's model terms at them, the
    tuner and the law (:mod:`pumactl.control.lanes`); the streamed metrics; the
    plant's RK4 period. Only the records and the divergence checks go member by
    member. ``lanes`` divides ``last - first``: the kernel passes a whole block as
    the range (``lanes = last - first``), or ``lanes = 1`` (fewer members than
    ``MIN_LANES``), a block of one per member: the plant's scalar RK4 step and the
    model's scalar terms, the same arithmetic in the same order, so the same bits. A
    diverged member's lane is flushed and left quiet. When the batch has one plant
    (``pw`` one row), every lane reads its weights from one column; the model's
    (``mw``) likewise: the same products, so the same bits.
    """
    # the bundles by name (bundles.unpacking's lines; a test holds them to it)
    pk = plant.pk
    pj = plant.pj
    pw = plant.pw
    visc = plant.visc
    coul = plant.coul
    cvel = plant.cvel
    friction = plant.friction
    mk = law_arrays.mk
    mj = law_arrays.mj
    mw = law_arrays.mw
    model = law_arrays.model
    gain_stack = law_arrays.gain_stack
    velocity_difference = law_arrays.velocity_difference
    lambda_tuning = law_arrays.lambda_tuning
    tuning_every = law_arrays.tuning_every
    tuning_consts = law_arrays.tuning_consts
    lam_row = law_arrays.lam_row
    ints = law_arrays.ints
    reals = law_arrays.reals
    n_signals = law_arrays.n_signals
    rq = drive.rq
    rqd = drive.rqd
    rqdd = drive.rqdd
    levels = drive.levels
    level_index = drive.level_index
    inject = drive.inject
    limit = drive.limit
    has_limit = drive.has_limit
    max_q = start.max_q
    max_qd = start.max_qd
    q0 = start.q0
    qd0 = start.qd0
    record = records.record
    rec_q = records.rec_q
    rec_v = records.rec_v
    rec_tau = records.rec_tau
    rec_s = records.rec_s
    rec_x = records.rec_x
    x_slots = records.x_slots
    measure = metrics.measure
    acc = metrics.acc
    k_tail = metrics.k_tail
    k_after = metrics.k_after
    m_start = metrics.m_start
    m_den = metrics.m_den
    has_step = metrics.has_step
    band = metrics.band
    deadband = metrics.deadband
    diverged_time = divergence.diverged_time
    diverged_joint = divergence.diverged_joint
    valid = divergence.valid
    T = t.shape[0]
    W = lanes
    hstep = 1.0 / rate / substeps
    nnz = pk.shape[0]
    shared_ref = rq.shape[1] == 1
    # the plant's lanes
    ql = np.empty((3, W))
    vl = np.empty((3, W))
    applied = np.zeros((3, W))
    # a batch of one plant (pw one row) shares its weights: one column for every lane
    wl = np.empty((nnz, 1 if pw.shape[0] == 1 else W))
    if pw.shape[0] == 1:
        for n in range(nnz):
            wl[n, 0] = pw[0, n]
    viscl = np.empty((3, W))
    coull = np.empty((3, W))
    lphi, lout, lst, la = lane_scratch(W)
    # the scalar plant, for a block of one
    qi = np.empty(3)
    vi = np.empty(3)
    ai = np.empty(3)
    sphi, sout, shb, srhs, sst, sa = rk4_scratch()
    # the law's lanes: the measured state, the model's terms there, gains, reference
    qml = np.zeros((3, W))
    vml = np.zeros((3, W))
    mwl = np.empty((mk.shape[0], 1 if mw.shape[0] == 1 else W))  # the model's, as wl
    if mw.shape[0] == 1:
        for n in range(mk.shape[0]):
            mwl[n, 0] = mw[0, n]
    mphi = np.empty((16, W))
    mout = np.zeros((39, W))
    n_gains = gain_stack.shape[0]
    gains = np.empty((n_gains, 3, W))
    ref = np.empty((3, 3, W))
    tau_l = np.zeros((3, W))
    s_l = np.zeros((3, W))
    limit_l = np.empty((3, W))
    # each lane's own law state: the velocity difference's and the tuner's memory (the
    # law's own comes from law_init, per block)
    q_prev = np.empty((3, W))
    edot_prev = np.zeros((3, W))
    signal_values = np.zeros((max(n_signals, 1), 3))
    member = np.empty(W, dtype=np.int64)
    active = np.empty(W, dtype=np.bool_)
    # the streamed metrics in lanes too: accumulators (3, SLOTS, W), the samples
    lacc = np.zeros((3, acc.shape[2], W))
    e_l = np.zeros((3, W))
    start_l = np.ones((3, W))
    den_l = np.ones((3, W))
    for base in range(first, last, W):
        for l in range(W):
            i = base + l
            member[l] = i
            active[l] = True
            for j in range(3):
                ql[j, l] = q0[i, j]
                vl[j, l] = qd0[i, j]
                viscl[j, l] = visc[i, j]
                coull[j, l] = coul[i, j]
                limit_l[j, l] = limit[i, j]
                applied[j, l] = 0.0
            if pw.shape[0] > 1:
                for n in range(nnz):
                    wl[n, l] = pw[i, n]
            if mw.shape[0] > 1:
                for n in range(mk.shape[0]):
                    mwl[n, l] = mw[i, n]
            if measure:
                for j in range(3):
                    start_l[j, l] = m_start[i, j]
                    den_l[j, l] = m_den[i, j]
                    for slot in range(acc.shape[2]):
                        lacc[j, slot, l] = acc[i, j, slot]
        gather_gains(member, gain_stack, gains)
        state = law_init(W, ints, reals)  # the law's state, zeroed for every block
        tuning_primed = False   # the block's lanes start together: one flag for all
        n_active = W
        for k in range(T):
            row = level_index[k]  # the disturbance's sample (no row view: hot)
            for l in range(W):  # what the controller measures
                for j in range(3):
                    qml[j, l] = (ql[j, l] + levels[row, member[l], j] if inject == 2
                                 else ql[j, l])
            if velocity_difference:
                for j in range(3):
                    for l in range(W):
                        vml[j, l] = 0.0 if k == 0 else (qml[j, l] - q_prev[j, l]) * rate
                        q_prev[j, l] = qml[j, l]
            else:
                for j in range(3):
                    for l in range(W):
                        vml[j, l] = vl[j, l]
            # --- the control law in lanes: pumactl.control.lanes, as the class declared
            gather_reference(rq, rqd, rqdd, k, member, shared_ref, ref)
            if model and W == 1:  # a block of one: the scalar terms, the same sums
                for j in range(3):
                    qi[j] = qml[j, 0]
                terms(qi, mk, mj, mw[0] if mw.shape[0] == 1 else mw[member[0]], sphi,
                      sout)
                for n in range(39):
                    mout[n, 0] = sout[n]
            elif model:
                terms_lanes(qml, mk, mj, mwl, mphi, mout)
            if lambda_tuning:  # lambda tuning (eqs. 104-106) before the law reads lambda
                tuning_primed = lambda_tuning_lanes(
                    k, tuning_every, tuning_consts, qml, vml, ref, gains[lam_row],
                    gains[n_gains - 2], gains[n_gains - 1], edot_prev, tuning_primed)
            law_step(k, qml, vml, ref, gains, mout, state, ints, reals, tau_l, s_l)
            if has_limit:
                for j in range(3):
                    for l in range(W):
                        tau_l[j, l] = min(limit_l[j, l], max(-limit_l[j, l], tau_l[j, l]))
            if record:
                for l in range(W):
                    if active[l]:
                        i = member[l]
                        record_lane(i, k, l, ql, vl, tau_l, s_l, rec_q, rec_v, rec_tau,
                                    rec_s)
                        if n_signals > 0:  # the law's signals, then the tuned lambda
                            law_record(state, gains, l, signal_values)
                            for x in range(n_signals):
                                for j in range(3):
                                    rec_x[x, i, k, j] = signal_values[x, j]
                        if lambda_tuning:
                            for j in range(3):
                                rec_x[n_signals, i, k, j] = gains[lam_row, j, l]
            if measure and k >= k_after:
                for l in range(W):
                    if active[l]:
                        for j in range(3):
                            hf_win[k - k_after, member[l] - hf_lo, j] = tau_l[j, l]
            for j in range(3):  # a quiet lane (a diverged run's) gets no torque
                for l in range(W):
                    torque = (tau_l[j, l] + levels[row, member[l], j] if inject == 1
                              else tau_l[j, l])
                    applied[j, l] = torque if active[l] else 0.0
            if measure:
                for j in range(3):
                    for l in range(W):
                        e_l[j, l] = ql[j, l] - ref[REF_Q, j, l]
                accumulate_lanes(lacc, k, T, t[k], e_l, ql, tau_l, s_l, k_tail, k_after,
                                 start_l, den_l, has_step, band, deadband)
            if k == T - 1:
                break
            if W == 1:  # one member: the scalar step (a lane of one is slower)
                i = member[0]
                for j in range(3):
                    qi[j] = ql[j, 0]
                    vi[j] = vl[j, 0]
                    ai[j] = applied[j, 0]
                rk4_period(qi, vi, ai, substeps, hstep, pk, pj,
                           pw[0] if pw.shape[0] == 1 else pw[i], visc[i], coul[i], cvel,
                           friction, sphi, sout, shb, srhs, sst, sa)
                for j in range(3):
                    ql[j, 0] = qi[j]
                    vl[j, 0] = vi[j]
            else:
                rk4_period_lanes(ql, vl, applied, substeps, hstep, pk, pj, wl, viscl,
                                 coull, cvel, friction, lphi, lout, lst, la)
            if any_out_of_bounds(ql, vl, active, max_q, max_qd):  # then which
                for l in range(W):
                    if not active[l]:
                        continue
                    for j in range(3):
                        qi[j] = ql[j, l]
                        vi[j] = vl[j, l]
                    bad = first_out_of_bounds(qi, vi, max_q, max_qd)
                    if bad < 0:
                        continue
                    if measure:  # its sums so far, before the NaN samples
                        flush_lane(lacc, l, acc[member[l]])
                    mark_diverged(member[l], k, bad, T, t, diverged_time, diverged_joint,
                                  valid, record, rec_q, rec_v, rec_tau, rec_s, rec_x,
                                  measure, acc, k_tail, k_after, m_start, m_den, has_step,
                                  band, deadband, hf_win, hf_lo)
                    active[l] = False
                    n_active -= 1
                    for j in range(3):  # a quiet lane from here (its values are unused)
                        ql[j, l] = 0.0
                        vl[j, l] = 0.0
                        applied[j, l] = 0.0
            if n_active == 0:
                break
        if measure:
            for l in range(W):
                if active[l]:
                    flush_lane(lacc, l, acc[member[l]])




def template_names() -> list[str]:
    """The module-level names :func:`lane_loop` reads, less the law's: what the generated
    module imports from here (``np`` comes with the generated module's header)."""
    read = {i.argval for i in dis.get_instructions(lane_loop) if i.opname == "LOAD_GLOBAL"}
    return sorted(read - set(vars(builtins)) - set(LAW_NAMES) - {"np"})


def _function_path(fn) -> tuple[str, str]:
    """(module, name) of a top-level numba function, for an import line."""
    py = getattr(fn, "py_func", fn)
    if "<locals>" in py.__qualname__ or "." in py.__qualname__:
        raise ValueError(f"lane law function {py.__qualname__} must be defined at a module's "
                         "top level (the kernel's loop imports it by name)")
    return py.__module__, py.__name__


@functools.lru_cache(maxsize=32)
def loop_source(law) -> str:
    """The generated module's body for ``law`` (a :class:`LaneLaw`): the imports, the
    hash of the compiled code it calls (numba's cache of the generated module does not
    see a change there), and :func:`lane_loop`'s source. Kept per law: reading the
    template's source costs 4.6 ms, a fifth of a single 10 s run."""
    names = template_names()
    lines = [f"from pumactl.sim.kernel.loop import {', '.join(names)}"]
    # the modules whose compiled code the loop calls: this one's, the template's callees'
    depends = [__name__, *(_function_path(globals()[n])[0] for n in names
                           if callable(globals()[n]))]
    for role, fn in law.functions().items():
        module, name = _function_path(fn)
        lines.append(f"from {module} import {name} as law_{role}")
        depends.append(module)
    sources = codecache.sources_hash(tuple(dict.fromkeys(depends)))
    return (f"# the {law.name} law's lane loop; compiled pumactl code it calls: {sources}\n"
            + "\n".join(lines) + "\n\n\n" + inspect.getsource(lane_loop))


# the laws whose compilation a command has announced already (probe.announce_default)
ANNOUNCED: set[str] = set()


@functools.lru_cache(maxsize=32)
def _compiled(text: str, name: str):
    fn, _cached = codecache.load(
        text, "lane_loop", DECORATOR, notice=None if name in ANNOUNCED else _say,
        compiling=f"compiling the simulation kernel for the {name} law (first run of this "
        "law only, about 30 s)...")
    return fn


def _say(text: str) -> None:
    """The compile notice, from the main process only (a sweep's workers stay quiet)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        print(f"warning: {text}", file=sys.stderr, flush=True)


def loop_for(law):
    """The compiled lane loop of ``law`` (a :class:`LaneLaw`), through the disk cache."""
    return _compiled(loop_source(law), law.name)


def is_cached(law) -> bool:
    """Whether ``law``'s loop is compiled on disk (else its first run compiles it)."""
    _fn, cached = codecache.load(loop_source(law), "lane_loop", DECORATOR)
    return cached
