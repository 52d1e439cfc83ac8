"""Straight-line dynamics for one arm's geometry, written as Python source for numba.

:func:`source` writes the articulated-body algorithm (RBDA Table 7.1) and the
recursive Newton-Euler algorithm (RBDA Table 5.1) of a chain as one long sequence of
scalar statements, for one lane of a block of SIMD lanes. What is fixed by the arm's
geometry is folded into the text: the joint kinds, the axes, the joints' fixed
rotations and offsets. A product with an exact 0 is dropped, a product with 1 or -1
is a copy or a negation, and the 6x6 matrices of the spatial algebra become only
the products that are not zero. What a Monte Carlo draw changes (mass, centre of
mass, inertia, armature) stays a per-lane input, so one compiled module serves every
drawn arm of the same geometry. :mod:`pumactl.plant.chain_lanes` compiles and runs it.

**Snapping.** A fixed rotation's entry within ``SNAP`` (1e-12) of 0, 1 or -1 is taken
as exactly that: a DH table's alpha of pi/2 gives cos = 6.1e-17, which is 0 in
intent. The geometry moves by at most 1e-12 rad; the chain is held to Pinocchio at
1e-10 relative (``tests/test_chain.py``).

**Rounding.** The text is evaluated by numba without fast-math: no reassociation and
no fused multiply-add. Every lane performs the same operations in the same order, so a
run's bits do not depend on its lane, its block or its batch.
"""

from __future__ import annotations

import numpy as np

from pumactl.plant.chain import REVOLUTE, Chain

SNAP = 1e-12
# The per-joint inputs, rows of the lane array ``P`` (PER_JOINT * n, W): the mass, the
# first moment h = m c (body frame), the rotational inertia about the body's origin
# (its six distinct entries), the armature
PER_JOINT = 11
MASS, H0, IXX, IXY, IXZ, IYY, IYZ, IZZ, ARMATURE = 0, 1, 4, 5, 6, 7, 8, 9, 10
GRAVITY = 9.81


def geometry(chain: Chain) -> tuple:
    """What the generated code folds in, hashable: per joint its kind, its fixed
    rotation and offset, its axis (snapped as the module says)."""
    return tuple((j.kind == REVOLUTE, _snap(j.origin_rotation), _snap(j.origin_translation,
                                                                      snap=False),
                  _snap(j.axis)) for j in chain.joints)


def _snap(x, snap: bool = True) -> tuple:
    out = []
    for v in np.asarray(x, dtype=float).ravel():
        v = float(v)
        if snap:
            for target in (0.0, 1.0, -1.0):
                if abs(v - target) <= SNAP:
                    v = target
        out.append(v + 0.0)  # -0.0 -> 0.0
    return tuple(out)


class _Code:
    """Scalar expressions with the constants folded: a value is a float (a constant) or
    the name of a local; every operation on names appends one statement."""

    def __init__(self, indent: str) -> None:
        self.lines: list[str] = []
        self.indent = indent
        self.count = 0

    def let(self, text: str) -> str:
        name = f"t{self.count}"
        self.count += 1
        self.lines.append(f"{self.indent}{name} = {text}")
        return name

    def line(self, text: str) -> None:
        self.lines.append(f"{self.indent}{text}")

    @staticmethod
    def lit(x) -> str:
        return f"({x!r})" if isinstance(x, float) and x < 0 else repr(x) \
            if isinstance(x, float) else x

    def mul(self, a, b):
        if isinstance(a, float) and isinstance(b, float):
            return a * b
        if isinstance(a, float):
            a, b = b, a  # the constant second
        if b == 0.0:
            return 0.0
        if b == 1.0:
            return a
        if b == -1.0:
            return self.neg(a)
        return self.let(f"{a} * {self.lit(b)}")

    def add(self, a, b):
        if isinstance(a, float) and isinstance(b, float):
            return a + b
        if isinstance(b, float) and b == 0.0:
            return a
        if isinstance(a, float) and a == 0.0:
            return b
        return self.let(f"{self.lit(a)} + {self.lit(b)}")

    def sub(self, a, b):
        if isinstance(a, float) and isinstance(b, float):
            return a - b
        if isinstance(b, float) and b == 0.0:
            return a
        if isinstance(a, float) and a == 0.0:
            return self.neg(b)
        return self.let(f"{self.lit(a)} - {self.lit(b)}")

    def neg(self, a):
        return -a if isinstance(a, float) else self.let(f"-{a}")

    def div(self, a, b):
        if isinstance(a, float) and a == 0.0:
            return 0.0
        return self.let(f"{self.lit(a)} / {self.lit(b)}")

    def dot(self, xs, ys):
        acc = 0.0
        for x, y in zip(xs, ys, strict=True):
            acc = self.add(acc, self.mul(x, y))
        return acc

    # --- 3-vectors and 3x3 matrices (lists)
    def cross(self, a, b):
        return [self.sub(self.mul(a[1], b[2]), self.mul(a[2], b[1])),
                self.sub(self.mul(a[2], b[0]), self.mul(a[0], b[2])),
                self.sub(self.mul(a[0], b[1]), self.mul(a[1], b[0]))]

    def vadd(self, a, b):
        return [self.add(x, y) for x, y in zip(a, b, strict=True)]

    def vsub(self, a, b):
        return [self.sub(x, y) for x, y in zip(a, b, strict=True)]

    def matvec(self, M, v):
        return [self.dot(row, v) for row in M]

    def tmatvec(self, M, v):  # M^T v
        return [self.dot([M[z][x] for z in range(3)], v) for x in range(3)]

    def scale(self, a, s):
        return [self.mul(x, s) for x in a]


class _Body:
    """One joint's frame and its body's inputs, as the generated code sees them."""

    def __init__(self, code: _Code, i: int, geo: tuple, q, s, c) -> None:
        revolute, rot0, pos0, axis = geo
        R0 = [list(rot0[3 * x:3 * x + 3]) for x in range(3)]
        k = list(axis)
        self.revolute = revolute
        self.axis = k
        if revolute:
            R = _rotation(code, k, s, c)
            # E = (R0 R)^T: parent to body coordinates; r the joint's origin in the parent
            RR = [[code.dot(R0[x], [R[z][y] for z in range(3)]) for y in range(3)]
                  for x in range(3)]
            self.E = [[RR[y][x] for y in range(3)] for x in range(3)]
            self.r = list(pos0)
        else:
            self.E = [[R0[y][x] for y in range(3)] for x in range(3)]
            self.r = [code.add(pos0[x], code.mul(code.dot(R0[x], k), q)) for x in range(3)]
        # S: the joint's motion subspace, [angular; linear]
        self.S = (k + [0.0] * 3) if revolute else ([0.0] * 3 + k)
        base = PER_JOINT * i
        self.m = f"p{base + MASS}"
        self.h = [f"p{base + H0 + x}" for x in range(3)]
        xx, xy, xz, yy, yz, zz = (f"p{base + n}" for n in (IXX, IXY, IXZ, IYY, IYZ, IZZ))
        self.Io = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
        self.armature = f"p{base + ARMATURE}"

    # motion vectors [w; v] parent -> body: w' = E w, v' = E (v - r x w)
    def to_body(self, code: _Code, m):
        w, v = m[:3], m[3:]
        return code.matvec(self.E, w) + code.matvec(self.E, code.vsub(v, code.cross(self.r, w)))

    # force vectors [n; f] body -> parent: f_p = E^T f, n_p = E^T n + r x f_p
    def to_parent(self, code: _Code, f):
        fp = code.tmatvec(self.E, f[3:])
        return code.vadd(code.tmatvec(self.E, f[:3]), code.cross(self.r, fp)) + fp

    def X(self, code: _Code):
        """The 6x6 motion transform [[E, 0], [-E r~, E]]."""
        Er = [[code.neg(code.dot(self.E[x], col)) for col in _skew_columns(code, self.r)]
              for x in range(3)]
        return ([self.E[x] + [0.0] * 3 for x in range(3)]
                + [Er[x] + self.E[x] for x in range(3)])

    def inertia_times(self, code: _Code, m):
        """The body's spatial inertia about its origin times [w; v]:
        [Io w + h x v; m v - h x w]."""
        w, v = m[:3], m[3:]
        return (code.vadd(code.matvec(self.Io, w), code.cross(self.h, v))
                + code.vsub(code.scale(v, self.m), code.cross(self.h, w)))

    def inertia_matrix(self, code: _Code):
        """[[Io, h~], [h~^T, m 1]] as a 6x6 of values (h~ v = h x v)."""
        h0, h1, h2 = self.h
        n0, n1, n2 = (code.neg(x) for x in self.h)
        m = self.m
        return [self.Io[0] + [0.0, n2, h1], self.Io[1] + [h2, 0.0, n0],
                self.Io[2] + [n1, h0, 0.0], [0.0, h2, n1, m, 0.0, 0.0],
                [n2, 0.0, h0, 0.0, m, 0.0], [h1, n0, 0.0, 0.0, 0.0, m]]


def _skew_columns(code: _Code, r):
    """The columns of r~ (r~ x = r x x)."""
    return [[0.0, r[2], code.neg(r[1])], [code.neg(r[2]), 0.0, r[0]],
            [r[1], code.neg(r[0]), 0.0]]


def _rotation(code: _Code, k, s, c):
    """The rotation by q about the unit axis ``k``: the elementary rotation when ``k`` is
    a coordinate axis, else Rodrigues' c 1 + s k~ + (1 - c) k k^T."""
    for a in range(3):
        if abs(k[a]) == 1.0 and all(k[b] == 0.0 for b in range(3) if b != a):
            sgn = k[a]
            ss = s if sgn > 0 else code.neg(s)
            R = [[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, c]]
            R[a][a] = 1.0
            b, d = (a + 1) % 3, (a + 2) % 3
            R[d][b] = ss
            R[b][d] = code.neg(ss)
            return R
    t = code.sub(1.0, c)
    kk = [[code.mul(t, k[x] * k[y]) for y in range(3)] for x in range(3)]
    sk = [code.mul(s, x) for x in k]
    skew = [[0.0, code.neg(sk[2]), sk[1]], [sk[2], 0.0, code.neg(sk[0])],
            [code.neg(sk[1]), sk[0], 0.0]]
    return [[code.add(code.add(c if x == y else 0.0, skew[x][y]), kk[x][y])
             for y in range(3)] for x in range(3)]


def _bodies(code: _Code, geo: tuple) -> list[_Body]:
    return [_Body(code, i, g, f"q{i}", f"s{i}", f"c{i}") for i, g in enumerate(geo)]


def _motion_cross(code: _Code, v, m):
    """v x m for motion vectors: [w x mw; w x mv + u x mw]."""
    w, u = v[:3], v[3:]
    return code.cross(w, m[:3]) + code.vadd(code.cross(w, m[3:]), code.cross(u, m[:3]))


def _force_cross(code: _Code, v, f):
    """v x* f: [w x n + u x f; w x f]."""
    w, u = v[:3], v[3:]
    return code.vadd(code.cross(w, f[:3]), code.cross(u, f[3:])) + code.cross(w, f[3:])


def _aba(code: _Code, bodies: list[_Body]) -> list:
    """The joint accelerations (names) of the articulated-body algorithm, inputs q{i},
    qd{i}, u{i} (the torque less the friction), s{i}, c{i} and the body inputs."""
    n = len(bodies)
    v = [0.0] * 6
    vs, cs, IAs, pAs, Xs = [], [], [], [], []
    for i, b in enumerate(bodies):
        Sqd = [code.mul(x, f"qd{i}") for x in b.S]
        v = code.vadd(b.to_body(code, v) if i else [0.0] * 6, Sqd)
        vs.append(v)
        cs.append(_motion_cross(code, v, Sqd))
        IAs.append(b.inertia_matrix(code))
        pAs.append(_force_cross(code, v, b.inertia_times(code, v)))
        Xs.append(b.X(code))
    Us, Ds, us = [None] * n, [None] * n, [None] * n
    for i in range(n - 1, -1, -1):
        b, IA = bodies[i], IAs[i]
        U = [code.dot(IA[x], b.S) for x in range(6)]
        D = code.add(code.dot(b.S, U), b.armature)
        u = code.sub(f"u{i}", code.dot(b.S, pAs[i]))
        Us[i], Ds[i], us[i] = U, D, u
        if i == 0:
            continue
        inv = code.div(1.0, D)
        Uinv = [code.mul(x, inv) for x in U]
        Ia = [[None] * 6 for _ in range(6)]
        for x in range(6):
            for y in range(x, 6):
                Ia[x][y] = Ia[y][x] = code.sub(IA[x][y], code.mul(U[x], Uinv[y]))
        ui = code.mul(u, inv)
        pa = [code.add(code.add(pAs[i][x], code.dot(Ia[x], cs[i])), code.mul(U[x], ui))
              for x in range(6)]
        X = Xs[i]
        IaX = [[code.dot(Ia[x], [X[z][y] for z in range(6)]) for y in range(6)]
               for x in range(6)]
        P = [row[:] for row in IAs[i - 1]]
        for x in range(6):
            for y in range(x, 6):
                P[x][y] = P[y][x] = code.add(P[x][y], code.dot([X[z][x] for z in range(6)],
                                                               [IaX[z][y] for z in range(6)]))
        IAs[i - 1] = P
        pAs[i - 1] = code.vadd(pAs[i - 1], b.to_parent(code, pa))
    acc = [0.0, 0.0, 0.0, 0.0, 0.0, GRAVITY]  # the base accelerates upwards: gravity
    qdd = []
    for i, b in enumerate(bodies):
        a = code.vadd(b.to_body(code, acc), cs[i])
        qi = code.div(code.sub(us[i], code.dot(Us[i], a)), Ds[i])
        qdd.append(qi)
        acc = code.vadd(a, [code.mul(x, qi) for x in b.S])
    return qdd


def _rnea(code: _Code, bodies: list[_Body], qd, qdd, gravity: float) -> list:
    """The rigid bodies' inverse dynamics M qdd + C qd qd + g (values per joint) for
    joint velocities ``qd`` and accelerations ``qdd`` (values)."""
    v = [0.0] * 6
    a = [0.0, 0.0, 0.0, 0.0, 0.0, gravity]
    forces = []
    for i, b in enumerate(bodies):
        Sqd = [code.mul(x, qd[i]) for x in b.S]
        v = code.vadd(b.to_body(code, v), Sqd)
        a = code.vadd(code.vadd(b.to_body(code, a), [code.mul(x, qdd[i]) for x in b.S]),
                      _motion_cross(code, v, Sqd))
        forces.append(code.vadd(b.inertia_times(code, a),
                                _force_cross(code, v, b.inertia_times(code, v))))
    tau = [None] * len(bodies)
    f = [0.0] * 6
    for i in range(len(bodies) - 1, -1, -1):
        b = bodies[i]
        f = code.vadd(f, forces[i])
        tau[i] = code.dot(b.S, f)
        if i:
            f = b.to_parent(code, f)
    return tau


def rows(names: tuple[str, ...], n: int) -> dict[str, int]:
    """The first row of each input of a generated function in its flat input ``IN``
    (rows of ``lanes`` values): the arm's inputs ``p`` first (PER_JOINT n rows, written
    once per block), then ``n`` rows per name in ``names``, then the sines and cosines."""
    out = {"p": 0}
    at = PER_JOINT * n
    for name in (*names, "sn", "cs"):
        out[name] = at
        at += n
    out["end"] = at
    return out


def _function(name: str, geo: tuple, names: tuple[str, ...], lanes: int, body) -> str:
    """A generated function ``name(w, IN, OUT)`` over lanes 0..w-1: IN and OUT are flat
    (rows of ``lanes``), so that every access is a constant offset from one of two
    arrays. (With a 2-D array per input, LLVM needed a run-time alias check per pair of
    rows, and gave up vectorising.)"""
    n = len(geo)
    at = rows(names, n)
    code = _Code(" " * 8)
    for i in range(n):
        for a in names:
            code.line(f"{a}{i} = IN[{(at[a] + i) * lanes} + l]")
        if geo[i][0]:
            code.line(f"s{i} = IN[{(at['sn'] + i) * lanes} + l]")
            code.line(f"c{i} = IN[{(at['cs'] + i) * lanes} + l]")
    for k in range(PER_JOINT * n):
        code.line(f"p{k} = IN[{(at['p'] + k) * lanes} + l]")
    for i, x in enumerate(body(code, _bodies(code, geo))):
        code.line(f"OUT[{i * lanes} + l] = {code.lit(x)}")
    return f"def {name}(w, IN, OUT):\n    for l in range(w):\n" + "\n".join(code.lines) + "\n"


ABA_INPUTS = ("q", "qd", "u")
MODEL_INPUTS = ("q", "qd", "qdr", "qddr")
GRAVITY_INPUTS = ("q",)


def aba_source(geo: tuple, lanes: int) -> str:
    """``aba_lanes(w, IN, OUT)``: the accelerations of the articulated-body algorithm,
    inputs ``ABA_INPUTS`` (u: the torque less the friction)."""
    return _function("aba_lanes", geo, ABA_INPUTS, lanes, _aba)


def model_source(geo: tuple, lanes: int) -> str:
    """``model_lanes(w, IN, OUT)``: the Slotine-Li model term M qdd_r + C(q, qd) qd_r +
    g with the armature, C in Christoffel form by polarisation: 0.25 (h(qd_r + qd) -
    h(qd_r - qd)) with h(x) = C(q, x) x; inputs ``MODEL_INPUTS``."""
    n = len(geo)

    def body(code, bodies):
        base = _rnea(code, bodies, [0.0] * n, [f"qddr{i}" for i in range(n)], GRAVITY)
        plus = [code.add(f"qdr{i}", f"qd{i}") for i in range(n)]
        minus = [code.sub(f"qdr{i}", f"qd{i}") for i in range(n)]
        up = _rnea(code, bodies, plus, [0.0] * n, 0.0)
        down = _rnea(code, bodies, minus, [0.0] * n, 0.0)
        return [code.add(code.add(base[i], code.mul(f"p{PER_JOINT * i + ARMATURE}",
                                                    f"qddr{i}")),
                         code.mul(0.25, code.sub(up[i], down[i]))) for i in range(n)]

    return _function("model_lanes", geo, MODEL_INPUTS, lanes, body)


def gravity_source(geo: tuple, lanes: int) -> str:
    """``gravity_lanes(w, IN, OUT)``: g(q); inputs ``GRAVITY_INPUTS``."""
    n = len(geo)
    return _function("gravity_lanes", geo, GRAVITY_INPUTS, lanes,
                     lambda code, bodies: _rnea(code, bodies, [0.0] * n, [0.0] * n, GRAVITY))


def operation_counts(geo: tuple) -> dict[str, int]:
    """The floating-point operations (multiplies, adds, subtracts, divides; a negation
    is not counted) of one lane of each generated function, for the roofline
    (``benchmarks/peers.py --arm``): every generated statement is one operation."""
    out = {}
    for name, fn in (("aba", aba_source), ("model", model_source),
                     ("gravity", gravity_source)):
        out[name] = sum(1 for line in fn(geo, 1).splitlines()
                        if any(op in line for op in (" * ", " + ", " - ", " / "))
                        and "IN[" not in line and "OUT[" not in line)
    return out
