"""The generated module of one arm: its dynamics in lanes
(:mod:`pumactl.plant.chain_codegen`) and the host side that runs them over a batch.

A chunk of members is gathered into blocks of ``LANES`` lanes (a row per joint, a
column per lane), the block's RK4 period, accelerations, model term or gravity runs
in the generated functions, and the results are scattered back. The template below
is filled in per arm (its joint count, its revolute joints, the rows of the
generated functions' flat inputs) and compiled through the disk cache by
:mod:`pumactl.plant.chain_loop`.
"""

from __future__ import annotations

from pumactl.plant.chain_codegen import (
    ABA_INPUTS,
    GRAVITY_INPUTS,
    MODEL_INPUTS,
    PER_JOINT,
    aba_source,
    gravity_source,
    model_source,
    rows,
)

# The host side; the {...} fields are filled in per arm.
_HOST = '''
N_JOINTS = {n}
REVOLUTE = {revolute}
LANES = {lanes}
ARM_ROWS = {arm_rows}
A_Q, A_QD, A_U, A_SN, A_CS, A_END = {aba_rows}
M_Q, M_QD, M_QDR, M_QDDR, M_SN, M_CS, M_END = {model_rows}
G_Q, G_SN, G_CS, G_END = {gravity_rows}


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _trig(w, X, q, sn, cs):
    """Rows sn.. and cs.. of X = the sine and cosine of rows q.. for every revolute
    joint, lanes 0..w-1."""
    for j in REVOLUTE:
        sincos_lanes(X[q + j, :w], X[sn + j, :w], X[cs + j, :w])


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather(x, base, w, X, row):
    """X[row + j, l] = x[base + l, j] for the block's lanes ((N, n) -> rows of X)."""
    for l in range(w):
        for j in range(N_JOINTS):
            X[row + j, l] = x[base + l, j]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _scatter(X, row, base, w, x):
    for l in range(w):
        for j in range(N_JOINTS):
            x[base + l, j] = X[row + j, l]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather_arm(Parm, first, base, w, X):
    """The block's lanes' link inputs into rows 0..ARM_ROWS-1 of X: row
    ``first + base + l`` of the members' arms, or row 0 when the batch has one arm."""
    for l in range(w):
        arm = 0 if Parm.shape[0] == 1 else first + base + l
        for p in range(ARM_ROWS):
            X[p, l] = Parm[arm, p]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather_friction(Farm, first, base, w, FL):
    """The block's lanes' friction (viscous, Coulomb forward and backward) into FL,
    chosen as :func:`_gather_arm` chooses its rows."""
    for l in range(w):
        arm = 0 if Farm.shape[0] == 1 else first + base + l
        for k in range(3):
            for j in range(N_JOINTS):
                FL[k, j, l] = Farm[arm, k, j]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _accel(w, Q, V, T, FL, cvel, friction, X, IN, OUT):
    """OUT (flat) = the accelerations at (Q, V) under the torque T (each (n, LANES))
    less the friction: viscous, and Coulomb (its level by direction, smoothed by
    tanh(qd / cvel); tanh has no vector form here, so that loop stays scalar)."""
    for j in range(N_JOINTS):
        for l in range(w):
            X[A_Q + j, l] = Q[j, l]
            X[A_QD + j, l] = V[j, l]
    if friction:
        for j in range(N_JOINTS):
            for l in range(w):
                qd = V[j, l]
                level = FL[1, j, l] if qd > 0 else FL[2, j, l]
                X[A_U + j, l] = T[j, l] - (FL[0, j, l] * qd + level * np.tanh(qd / cvel))
    else:
        for j in range(N_JOINTS):
            for l in range(w):
                X[A_U + j, l] = T[j, l]
    _trig(w, X, A_Q, A_SN, A_CS)
    aba_lanes(w, IN, OUT)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _stage(w, Q, V, h, DQ, DV, SQ, SV):
    for j in range(N_JOINTS):
        for l in range(w):
            SQ[j, l] = Q[j, l] + h * DQ[j, l]
            SV[j, l] = V[j, l] + h * DV[j, l]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def rk4_chunk(q, v, tau, h, substeps, Parm, Farm, cvel, friction, first, qo, vo):
    """One control period of classical RK4 (``substeps`` steps of ``h``, the torque
    held) for members ``first`` .. ``first + len(q)`` of the batch, into ``qo``, ``vo``
    (each (N, n)); ``Parm`` (M, ARM_ROWS) and ``Farm`` (M, 3, n) the members' arms
    (M = 1: one for all). Releases the GIL: threads run disjoint chunks."""
    N = q.shape[0]
    W = LANES
    IN = np.zeros(A_END * W)
    X = IN.reshape((A_END, W))
    KS = np.zeros((4, N_JOINTS * W))
    K = KS.reshape((4, N_JOINTS, W))
    Q = np.zeros((N_JOINTS, W))
    V = np.zeros((N_JOINTS, W))
    T = np.zeros((N_JOINTS, W))
    SQ = np.zeros((3, N_JOINTS, W))
    SV = np.zeros((3, N_JOINTS, W))
    FL = np.zeros((3, N_JOINTS, W))
    h2 = h / 2.0
    h6 = h / 6.0
    for base in range(0, N, W):
        w = min(W, N - base)
        _gather(q, base, w, Q, 0)
        _gather(v, base, w, V, 0)
        _gather(tau, base, w, T, 0)
        _gather_arm(Parm, first, base, w, X)
        _gather_friction(Farm, first, base, w, FL)
        for _ in range(substeps):
            _accel(w, Q, V, T, FL, cvel, friction, X, IN, KS[0])
            _stage(w, Q, V, h2, V, K[0], SQ[0], SV[0])
            _accel(w, SQ[0], SV[0], T, FL, cvel, friction, X, IN, KS[1])
            _stage(w, Q, V, h2, SV[0], K[1], SQ[1], SV[1])
            _accel(w, SQ[1], SV[1], T, FL, cvel, friction, X, IN, KS[2])
            _stage(w, Q, V, h, SV[1], K[2], SQ[2], SV[2])
            _accel(w, SQ[2], SV[2], T, FL, cvel, friction, X, IN, KS[3])
            for j in range(N_JOINTS):
                for l in range(w):
                    Q[j, l] = Q[j, l] + h6 * (V[j, l] + 2.0 * (SV[0, j, l] + SV[1, j, l])
                                              + SV[2, j, l])
                    V[j, l] = V[j, l] + h6 * (K[0, j, l] + 2.0 * (K[1, j, l] + K[2, j, l])
                                              + K[3, j, l])
        _scatter(Q, 0, base, w, qo)
        _scatter(V, 0, base, w, vo)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def accel_chunk(q, v, tau, Parm, Farm, cvel, friction, first, out):
    """The joint accelerations of members ``first`` .. into ``out`` (N, n)."""
    N = q.shape[0]
    W = LANES
    IN = np.zeros(A_END * W)
    X = IN.reshape((A_END, W))
    OUT = np.zeros(N_JOINTS * W)
    Q = np.zeros((N_JOINTS, W))
    V = np.zeros((N_JOINTS, W))
    T = np.zeros((N_JOINTS, W))
    FL = np.zeros((3, N_JOINTS, W))
    for base in range(0, N, W):
        w = min(W, N - base)
        _gather(q, base, w, Q, 0)
        _gather(v, base, w, V, 0)
        _gather(tau, base, w, T, 0)
        _gather_arm(Parm, first, base, w, X)
        _gather_friction(Farm, first, base, w, FL)
        _accel(w, Q, V, T, FL, cvel, friction, X, IN, OUT)
        _scatter(OUT.reshape((N_JOINTS, W)), 0, base, w, out)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def model_chunk(q, qd, qdr, qddr, Parm, first, out):
    """The Slotine-Li model term of members ``first`` .. into ``out`` (N, n)."""
    N = q.shape[0]
    W = LANES
    IN = np.zeros(M_END * W)
    X = IN.reshape((M_END, W))
    OUT = np.zeros(N_JOINTS * W)
    for base in range(0, N, W):
        w = min(W, N - base)
        _gather(q, base, w, X, M_Q)
        _gather(qd, base, w, X, M_QD)
        _gather(qdr, base, w, X, M_QDR)
        _gather(qddr, base, w, X, M_QDDR)
        _gather_arm(Parm, first, base, w, X)
        _trig(w, X, M_Q, M_SN, M_CS)
        model_lanes(w, IN, OUT)
        _scatter(OUT.reshape((N_JOINTS, W)), 0, base, w, out)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def gravity_chunk(q, Parm, first, out):
    """g(q) of members ``first`` .. into ``out`` (N, n)."""
    N = q.shape[0]
    W = LANES
    IN = np.zeros(G_END * W)
    X = IN.reshape((G_END, W))
    OUT = np.zeros(N_JOINTS * W)
    for base in range(0, N, W):
        w = min(W, N - base)
        _gather(q, base, w, X, G_Q)
        _gather_arm(Parm, first, base, w, X)
        _trig(w, X, G_Q, G_SN, G_CS)
        gravity_lanes(w, IN, OUT)
        _scatter(OUT.reshape((N_JOINTS, W)), 0, base, w, out)
'''

DECORATOR = '@numba.njit(cache=True, nogil=True, error_model="numpy")'
LANES = 64


def module_source(geo: tuple, lanes: int = LANES) -> str:
    """The generated module's body for an arm's geometry: the three dynamics functions
    in lanes and the host side (``rk4_chunk``, ``accel_chunk``, ``model_chunk``,
    ``gravity_chunk``). The entry :func:`pumactl.plant.codecache.load` decorates is
    ``rk4_chunk``; the rest carry their decorators."""
    n = len(geo)
    revolute = tuple(i for i, g in enumerate(geo) if g[0])
    dyn = "\n\n".join(f"{DECORATOR}\n{f(geo, lanes)}" for f in (aba_source, model_source,
                                                                gravity_source))

    def offsets(names):
        at = rows(names, n)
        return repr(tuple(at[k] for k in (*names, "sn", "cs", "end")))

    host = _HOST.format(n=n, revolute=repr(revolute), lanes=lanes,
                        arm_rows=PER_JOINT * n, aba_rows=offsets(ABA_INPUTS),
                        model_rows=offsets(MODEL_INPUTS), gravity_rows=offsets(GRAVITY_INPUTS))
    if not revolute:  # no angle to take the sine of (numba cannot loop over ())
        host = host.replace("    for j in REVOLUTE:\n        sincos_lanes(X[q + j, :w], "
                            "X[sn + j, :w], X[cs + j, :w])\n", "    pass\n")
    host = host.replace(f"{DECORATOR}\ndef rk4_chunk(", "def rk4_chunk(")
    return ("from pumactl.plant.lanes import sincos_lanes\n\n"
            f"# the arm's geometry: {n} joints\n\n" + dyn + "\n" + host)
