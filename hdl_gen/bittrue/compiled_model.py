"""The integer model compiled: numba code generated from the datapath's op graph.

:func:`hdl_gen.design.graph.record` turns :func:`hdl_gen.design.datapath.joint_datapath` into a
straight-line program of integer ops; :func:`source` writes that program as a
Python function over int64 arrays (a loop over the batch and the joints, one
statement per op, with the narrowing of :mod:`hdl_gen.bittrue.model`: products and
aligned sums exact, round half up or floor, clamp and count the clamp), and
:func:`compile_sample` compiles it with numba, through a disk cache
(:mod:`pumactl.plant.codecache`) so that only the first process pays for it. So the
compiled model is not a
second description of the datapath: it is generated from the same one, and
tests hold it to the numpy model (:class:`hdl_gen.bittrue.model.IntegerDatapath`, the
reference) bit for bit.
"""

from __future__ import annotations

import functools
import sys

import numpy as np

from hdl_gen.design.families import PRIMITIVES
from hdl_gen.design.graph import GraphOps, record
from pumactl.plant import codecache

try:  # numba is a pumactl dependency; without it the numpy model runs
    import numba

    from pumactl.plant import jit  # noqa: F401 - a cache that cannot be written never fails a run
except ImportError:  # pragma: no cover
    numba = None


def _narrow_lines(var: str, n, label_index: int, scale: float | None = None) -> list[str]:
    """A narrowing's statements; with ``scale`` (the value of one unit of ``var``, as
    ``NumpyOps._narrow`` scales it), also the largest |value| before it, for hdl-ranges."""
    out = []
    if scale is not None:
        out += ["if ext_on:", f"    e = abs({var}) * {scale!r}",
                f"    if e > ext[{label_index}, i]:", f"        ext[{label_index}, i] = e"]
    if n.shift > 0 and n.floor:
        out.append(f"{var} = {var} >> {n.shift}")
    elif n.shift > 0:
        out.append(f"{var} = ({var} + {1 << (n.shift - 1)}) >> {n.shift}")
    elif n.shift < 0:
        out.append(f"{var} = {var} << {-n.shift}")
    out += [f"if {var} < {n.lo}:", f"    {var} = {n.lo}", f"    sat[{label_index}, i, j] += 1",
            f"elif {var} > {n.hi}:", f"    {var} = {n.hi}",
            f"    sat[{label_index}, i, j] += 1"]
    return out


def source(g: GraphOps, member: bool = False) -> tuple[str, dict]:
    """The generated function's source and its layout (argument order, labels, states).

    The function is ``sample(inputs, gains, states, thetas, tau, s, sat)`` (with
    ``member``: ``sample_member(..., i)``, batch member ``i`` only):
    ``inputs`` (5, N, n) in :data:`hdl_gen.bittrue.model.INPUTS` order (n joints), ``gains``
    (G, N, n), ``states`` (S, N, n) read and written in place, ``thetas`` (B, N, n, rules)
    likewise, outputs ``tau`` and ``s`` (N, n), ``sat`` (L, N, n) clamp counts.
    """
    from hdl_gen.design.datapath import INPUTS

    spec = g.spec
    gains = sorted({n.label for n in g.nodes if n.kind == "gain"})
    states = sorted({n.label for n in g.nodes if n.kind == "state"}
                    | {e.name for e in g.effects if e.kind == "update"})
    banks = list(spec.estimators)
    labels: list[str] = []
    for n in g.nodes:
        if (n.kind in ("mul", "add") or n.kind in PRIMITIVES) and n.label not in labels:
            labels.append(n.label)
    name: dict[tuple[int, str], str] = {}
    body: list[str] = []
    for n in g.nodes:
        k, v = n.kind, f"v{n.id}"
        if k == "const":
            body.append(f"{v} = {n.params['code']}")
        elif k == "input":
            body.append(f"{v} = inputs[{INPUTS.index(n.label)}, i, j]")
        elif k == "gain":
            body.append(f"{v} = gains[{gains.index(n.label)}, i, j]")
        elif k == "state":
            body.append(f"{v} = states[{states.index(n.label)}, i, j]")
        elif k in ("mul", "add"):
            a, b = (name[(x.node.id, x.port)] for x in n.args)
            if k == "mul":
                body.append(f"{v} = {a} * {b}")
            else:
                op = "-" if n.params["subtract"] else "+"
                body.append(f"{v} = ({a} << {n.params['shift_a']}) {op} ({b} << "
                            f"{n.params['shift_b']})")
            nar = n.params["narrowing"]
            scale = 2.0 ** -(n.fmt.frac + nar.shift) if member else None
            body += _narrow_lines(v, nar, labels.index(n.label), scale)
        elif k == "split":
            u = name[(n.args[0].node.id, n.args[0].port)]
            frac, top = n.params["frac"], n.params["count"] - 2
            body += [f"{v}_i = {u} >> {frac}", f"if {v}_i > {top}:", f"    {v}_i = {top}",
                     f"{v}_t = {u} - ({v}_i << {frac})"]
            name[(n.id, "index")], name[(n.id, "t")] = f"{v}_i", f"{v}_t"
            continue
        elif k == "one_minus":
            t = name[(n.args[0].node.id, n.args[0].port)]
            body.append(f"{v} = {1 << n.fmt.frac} - {t}")
        elif k == "select":
            f, a, b = (name[(x.node.id, x.port)] for x in n.args)
            body.append(f"{v} = {a} if {f} != 0 else {b}")
        elif k == "rule_read":
            iq, ix = (name[(x.node.id, x.port)] for x in n.args)
            c0, c1 = n.params["corner"]
            nx = spec.partitions[n.params["bank"]].n
            body.append(f"{v} = thetas[{banks.index(n.params['bank'])}, i, j, "
                        f"({iq} + {c0}) * {nx} + ({ix} + {c1})]")
        elif k in PRIMITIVES:  # a family's kind (hdl_gen.design.families)
            args = [name[(x.node.id, x.port)] for x in n.args]
            body += PRIMITIVES[k].emit(v, args, n, labels.index(n.label), member)
        else:  # pragma: no cover - every kind GraphOps records is above
            raise AssertionError(k)
        name[(n.id, "y")] = v
    # the registers take their new values at the end of the sample, after every read
    for e in g.effects:
        val = name[(e.value.node.id, e.value.port)]
        if e.kind == "update":
            body.append(f"states[{states.index(e.name)}, i, j] = {val}")
        elif e.kind == "rule_write":
            iq, ix = (name[(x.node.id, x.port)] for x in e.args)
            c0, c1 = e.params["corner"]
            nx = spec.partitions[e.name].n
            body.append(f"thetas[{banks.index(e.name)}, i, j, ({iq} + {c0}) * {nx} + "
                        f"({ix} + {c1})] = {val}")
        elif e.kind == "output":
            body.append(f"{e.name}[i, j] = {val}")
    # the format of each label's last narrowing (NumpyOps keeps the last one it saw)
    formats = {n.label: n.fmt for n in g.nodes if n.kind in ("mul", "add")
               or n.kind in PRIMITIVES}
    layout = {"gains": gains, "states": states, "banks": banks, "labels": labels,
              "formats": [formats[label] for label in labels]}
    if member:  # one batch member, ``i`` given: the closed loop's kernel calls this
        lines = ["def sample_member(inputs, gains, states, thetas, tau, s, sat, ext, ext_on, "
                 "i):",
                 f"    for j in range({spec.joints}):"]
        lines += ["        " + b for b in body]
    else:
        lines = ["def sample(inputs, gains, states, thetas, tau, s, sat):",
                 "    for i in range(inputs.shape[1]):",
                 f"        for j in range({spec.joints}):"]
        lines += ["            " + b for b in body]
    return "\n".join(lines) + "\n", layout


def _say(line: str) -> None:
    """The compile notice, from the main process only (a sweep's workers stay quiet)."""
    import multiprocessing

    if multiprocessing.parent_process() is None:
        print(line, file=sys.stderr, flush=True)


@functools.lru_cache(maxsize=32)
def _compile(text: str):
    """The generated function compiled, through the disk cache
    (:mod:`pumactl.plant.codecache`)."""
    fn, _cached = codecache.load(
        text, "sample", "@numba.njit(cache=True, nogil=True)", notice=_say,
        compiling="compiling the fixed-point datapath (first run of this design only, "
                  "about 10 s)...")
    return fn


def compile_sample(spec) -> tuple:
    """(compiled function, layout) for a spec; None if numba is missing."""
    if numba is None:
        return None
    text, layout = source(record(spec))
    return _compile(text), layout


class CompiledDatapath:
    """:class:`hdl_gen.bittrue.model.IntegerDatapath` with the generated numba kernel: the same
    registers (``registers.state``, ``registers.theta``), the same ``saturations``."""

    def __init__(self, datapath, fn, layout) -> None:
        self.dp, self.fn, self.layout = datapath, fn, layout
        self._registers = None

    def _bind(self) -> None:
        """Stack the registers once per reset, and make the datapath's registers views
        of the stacks: each sample then writes them in place, with no copy."""
        dp, lay = self.dp, self.layout
        n, nj = dp.n, dp.spec.joints
        self._states = np.zeros((len(lay["states"]), n, nj), np.int64)
        for k, name in enumerate(lay["states"]):
            if name in dp.registers.state:
                self._states[k] = dp.registers.state[name]
            dp.registers.state[name] = self._states[k]
        rules = dp.spec.rules if lay["banks"] else 1
        self._thetas = np.zeros((len(lay["banks"]), n, nj, rules), np.int64)
        for k, bank in enumerate(lay["banks"]):
            self._thetas[k] = dp.registers.theta[bank]
            dp.registers.theta[bank] = self._thetas[k]
        # clamp counts accumulate in place: dp.saturations holds views of the stack
        self._sat = np.zeros((len(lay["labels"]), n, nj), np.int64)
        for k, label in enumerate(lay["labels"]):
            if label in dp.saturations:
                self._sat[k] = dp.saturations[label]
            dp.saturations[label] = self._sat[k]
        self._inp = np.zeros((5, n, nj), np.int64)
        self._real = np.zeros((5, n, nj))
        self._gains = np.zeros((len(lay["gains"]), n, nj), np.int64)
        self._gain_ids: tuple = ()
        self._registers = dp.registers

    def sample(self, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One sample on input codes name -> (N, n) (or (n,)); returns tau and s codes."""
        from hdl_gen.design.datapath import INPUTS

        if self._registers is not self.dp.registers:  # a reset made new registers
            self._bind()
        for k, name in enumerate(INPUTS):
            self._inp[k] = inputs[name]
        return self._run()

    def sample_floats(self, values, scale, lo, hi, hits) -> dict[str, np.ndarray]:
        """:meth:`sample` on real inputs (the five of ``INPUTS``, in order, each (N, n) or
        (n,)), quantised in compiled code as ``Fx.quantize`` does (round half up, NaN to
        0, saturate): ``scale``, ``lo``, ``hi`` (5,) per input; ``hits`` (5, N, n) counts
        the saturated inputs."""
        if self._registers is not self.dp.registers:
            self._bind()
        for k, value in enumerate(values):
            self._real[k] = value
        _quantize(self._real, scale, lo, hi, self._inp, hits)
        return self._run()

    def _run(self) -> dict[str, np.ndarray]:
        dp, lay = self.dp, self.layout
        # gains are restacked when one was rewritten (a supervisor may write lambda
        # between samples); else the stack of the last sample stands
        current = tuple(id(dp.gains[k]) for k in lay["gains"])
        if current != self._gain_ids:
            for k, name in enumerate(lay["gains"]):
                self._gains[k] = dp.gains[name]
            self._gain_ids = current
        n = dp.n
        tau, s = (np.zeros((n, dp.spec.joints), np.int64) for _ in range(2))
        self.fn(self._inp, self._gains, self._states, self._thetas, tau, s, self._sat)
        return {"tau": tau, "s": s}


if numba is not None:

    @numba.njit(cache=True, nogil=True, inline="always")  # per input and period
    def quantize_code(x, scale, lo, hi):
        """``Fx.quantize`` of one value: (the int64 code, whether it saturated); round half
        up, NaN to 0, clamp to [lo, hi] (integers as floats)."""
        v = np.floor(x * scale + 0.5)
        if v != v:
            v = 0.0
        c = min(max(v, lo), hi)
        return np.int64(c), c != v

    @numba.njit(cache=True, nogil=True)
    def _quantize(x, scale, lo, hi, codes, hits):
        for k in range(x.shape[0]):
            for i in range(x.shape[1]):
                for j in range(x.shape[2]):
                    codes[k, i, j], hit = quantize_code(x[k, i, j], scale[k], lo[k], hi[k])
                    if hit:
                        hits[k, i, j] += 1
