"""The datapath as an operation graph, and its list schedule onto a budget of multipliers.

:class:`GraphOps` is a third backend of :class:`hdl_gen.design.datapath.Ops`: running
:func:`hdl_gen.design.datapath.joint_datapath` on it records every op (with its
operands, formats and narrowing) instead of computing it. The serial
architecture (:mod:`hdl_gen.rtl.serial`) builds its RTL from that graph, so the
integer model, the RTL and the vectors still come from one description.

:func:`schedule` places the ops of one joint's sample on clock cycles:

- every op ends in a register, so a result is read one cycle after its op;
  a product two (the product register, then the narrowing's), a consequent
  two (the synchronous RAM, then a capture register);
- at most ``multipliers`` products per cycle, each bound to one of the
  hardware multipliers; at most one read and one write per cycle on each
  estimator's consequent RAM;
- adders, the fuzzy-set split, ``1 - t`` and the velocity select are not
  shared: a dedicated adder costs fewer LUTs than the operand multiplexers
  that sharing it would need;
- a state register is written after every op that reads it.

It is a list scheduler: at each cycle the ready multiplies go first by the
length of their longest path to the end of the sample (the usual priority).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

from hdl_gen.design.datapath import FuzzyRuleOps, Narrowing, Ops
from hdl_gen.design.families import PRIMITIVES
from hdl_gen.design.fixed import FixedSpec, QFormat
from hdl_gen.design.sqrt import GraphSqrt

SOURCES = ("input", "gain", "const", "state")   # valid all sample long: no cycle
LATENCY = {"mul": 2, "add": 1, "split": 1, "one_minus": 1, "select": 1, "rule_read": 2}


def latency(node) -> int:
    """Cycles from an op's issue to its result (a family's kind: its own)."""
    kind = node.kind
    return LATENCY[kind] if kind in LATENCY else PRIMITIVES[kind].latency(node)


@dataclass(eq=False)
class Node:
    """One op of the graph (or a source). ``args`` are the operand values."""

    id: int
    kind: str
    fmt: QFormat
    args: tuple = ()
    params: dict = field(default_factory=dict)
    label: str = ""
    block: str = ""


@dataclass(frozen=True, eq=False)
class GVal:
    """A value of the graph: output ``port`` of ``node`` ("y", or "index" / "t" of a split)."""

    node: Node
    fmt: QFormat
    port: str = "y"


@dataclass(eq=False)
class Effect:
    """A write at the end of the sample's ops: a state update, a consequent write, an output."""

    kind: str                     # "update" | "rule_write" | "output"
    name: str                     # state name, estimator bank, or output name
    value: GVal
    params: dict = field(default_factory=dict)
    args: tuple = ()              # (iq, ix) of a consequent write


class GraphOps(Ops, FuzzyRuleOps, GraphSqrt):
    """Records :func:`~hdl_gen.design.datapath.joint_datapath` as :class:`Node` objects."""

    def __init__(self, spec: FixedSpec) -> None:
        super().__init__(spec)
        self.nodes: list[Node] = []
        self.effects: list[Effect] = []
        self._sources: dict[tuple, GVal] = {}

    def _node(self, kind, fmt, args=(), label="", **params) -> Node:
        node = Node(len(self.nodes), kind, fmt, tuple(args), params, label, self.block_name)
        self.nodes.append(node)
        return node

    def _source(self, kind, key, fmt, **params) -> GVal:
        k = (kind, key, fmt)
        if k not in self._sources:
            self._sources[k] = GVal(self._node(kind, fmt, label=str(key), **params), fmt)
        return self._sources[k]

    def _is_const(self, v) -> bool:
        return v.node.kind == "const"

    def _mul(self, a, b, n: Narrowing, fmt, label):
        if self._is_const(a):  # the constant second, as the other backends do
            a, b = b, a
        return GVal(self._node("mul", fmt, (a, b), label, narrowing=n), fmt)

    def _add(self, a, b, sa, sb, subtract, n: Narrowing, fmt, label):
        return GVal(self._node("add", fmt, (a, b), label, shift_a=sa, shift_b=sb,
                               subtract=subtract, narrowing=n), fmt)

    def _split(self, u, count, t_fmt, label):
        node = self._node("split", t_fmt, (u,), label, count=count, frac=u.fmt.frac)
        return GVal(node, QFormat(index_bits(count), 0), "index"), GVal(node, t_fmt, "t")

    def _one_minus(self, t, label):
        return GVal(self._node("one_minus", t.fmt, (t,), label), t.fmt)

    def _select(self, flag, a, b, label):
        return GVal(self._node("select", a.fmt, (flag, a, b), label), a.fmt)

    def _input(self, name, fmt):
        return self._source("input", name, fmt)

    def _gain(self, name, fmt):
        return self._source("gain", name, fmt)

    def _const(self, code, fmt):
        return self._source("const", code, fmt, code=code)

    def _state(self, name, fmt):
        return self._source("state", name, fmt)

    def _update(self, name, value):
        self.effects.append(Effect("update", name, value))

    def _rule_read(self, bank, iq, ix, corner, fmt):
        return GVal(self._node("rule_read", fmt, (iq, ix), f"{bank}.theta{corner}",
                               bank=bank, corner=corner), fmt)

    def _rule_write(self, bank, iq, ix, corner, value):
        self.effects.append(Effect("rule_write", bank, value, {"corner": corner}, (iq, ix)))

    def _output(self, name, value):
        self.effects.append(Effect("output", name, value))


def index_bits(count: int) -> int:
    """Bits of a signed set index in [-count, count) (as the other backends size it)."""
    return max(count.bit_length() + 1, 2)


def record(spec: FixedSpec) -> GraphOps:
    """One joint's sample of the datapath, as a graph."""
    ops = GraphOps(spec)
    spec.law.run(ops)
    return ops


@dataclass
class Schedule:
    """Where every op and effect of one joint's sample runs.

    ``cycle[node.id]`` and ``effect_cycle[i]`` are cycles from the start of the
    joint's pass; ``unit[node.id]`` the multiplier of a product; ``length`` the
    cycles of one pass (the last one writes the outputs).
    """

    graph: GraphOps
    multipliers: int
    cycle: dict[int, int]
    unit: dict[int, int]
    effect_cycle: list[int]
    length: int

    def ready_at(self, value: GVal) -> int:
        """First cycle at which ``value`` can be read."""
        node = value.node
        if node.kind in SOURCES:
            return 0
        return self.cycle[node.id] + latency(node)

    def multiplies_per_cycle(self) -> list[int]:
        counts = [0] * self.length
        for node_id in self.unit:
            counts[self.cycle[node_id]] += 1
        return counts


def _ops(graph: GraphOps) -> list[Node]:
    return [n for n in graph.nodes if n.kind not in SOURCES]


def _priorities(graph: GraphOps) -> dict[int, int]:
    """Longest path (in cycles) from each op to the end of the sample."""
    users: dict[int, list[Node]] = defaultdict(list)
    for node in _ops(graph):
        for a in node.args:
            users[a.node.id].append(node)
    sink_users = defaultdict(int)
    for e in graph.effects:
        for v in (e.value, *e.args):
            sink_users[v.node.id] = 1
    prio: dict[int, int] = {}
    for node in reversed(_ops(graph)):  # recorded in dependency order
        below = [prio[u.id] for u in users[node.id]]
        prio[node.id] = latency(node) + max(below + [sink_users[node.id]])
    return prio


def schedule(graph: GraphOps, multipliers: int) -> Schedule:
    """List-schedule one joint's sample onto ``multipliers`` hardware multipliers."""
    if multipliers < 1:
        raise ValueError("at least one multiplier")
    ops = _ops(graph)
    prio = _priorities(graph)
    cycle: dict[int, int] = {}
    unit: dict[int, int] = {}
    unit_variants: list[set] = [set() for _ in range(multipliers)]
    unit_ops = [0] * multipliers
    ram_reads: dict[tuple[str, int], int] = defaultdict(int)
    pending = list(ops)
    t = 0

    def ready(v: GVal) -> int:
        node = v.node
        if node.kind in SOURCES:
            return 0
        return cycle[node.id] + latency(node) if node.id in cycle else -1

    while pending:
        free = list(range(multipliers))
        candidates = [n for n in pending if all(0 <= ready(a) <= t for a in n.args)]
        candidates.sort(key=lambda n: (-prio[n.id], n.id))
        for node in candidates:
            if node.kind == "mul":
                if not free:
                    continue
                sig = _mul_signature(node)
                # bind to a multiplier that already narrows this way: fewer variants
                best = min(free, key=lambda u: (sig not in unit_variants[u], unit_ops[u], u))
                free.remove(best)
                unit[node.id] = best
                unit_variants[best].add(sig)
                unit_ops[best] += 1
            elif node.kind == "rule_read":
                key = (node.params["bank"], t)
                if ram_reads[key]:
                    continue
                ram_reads[key] = 1
            cycle[node.id] = t
        pending = [n for n in pending if n.id not in cycle]
        t += 1
    effect_cycle = _place_effects(graph, cycle, ready)
    ends = [ready(e.value) for e in graph.effects if e.kind == "output"]
    length = max([c + 1 for c in effect_cycle] + [e + 1 for e in ends] + [1])
    # the outputs are written in the last cycle of the pass
    effect_cycle = [length - 1 if e.kind == "output" else c
                    for e, c in zip(graph.effects, effect_cycle, strict=True)]
    return Schedule(graph, multipliers, cycle, unit, effect_cycle, length)


def _place_effects(graph: GraphOps, cycle: dict[int, int], ready) -> list[int]:
    readers: dict[str, int] = defaultdict(int)   # state name -> last cycle it is read
    for node in _ops(graph):
        for a in node.args:
            if a.node.kind == "state":
                readers[a.node.label] = max(readers[a.node.label], cycle[node.id])
    writes: dict[tuple[str, int], int] = defaultdict(int)
    out = []
    for e in graph.effects:
        t = max([ready(v) for v in (e.value, *e.args)])
        if e.kind == "update":
            t = max(t, readers[e.name])
        elif e.kind == "rule_write":
            while writes[(e.name, t)]:
                t += 1
            writes[(e.name, t)] = 1
        out.append(t)
    return out


def _mul_signature(node: Node) -> tuple:
    n = node.params["narrowing"]
    return (n.shift, n.lo, n.hi, n.floor, node.fmt.width)


# --- range proof: narrowings whose clamp can never act ----------------------------------

def _full(fmt: QFormat) -> tuple[int, int]:
    """Every code a ``fmt.width``-bit port or register can hold."""
    return -(1 << (fmt.width - 1)), (1 << (fmt.width - 1)) - 1



def intervals(g: GraphOps, runtime_gains: bool = True) -> tuple[dict, set[str]]:
    """The integer range of every value and the proven labels (see :func:`_analyse`)."""
    box, proven, _exact = _analyse(g, runtime_gains)
    return box, proven


def _analyse(g: GraphOps, runtime_gains: bool = True) -> tuple[dict, set[str], dict]:
    """Interval arithmetic over the graph: the integer range of every value, and the labels
    of the narrowings whose result provably lies within its bounds (so the clamp never
    acts, for any input code, gain code and state).

    Sources: an input port, a runtime gain register and a state register may hold any
    code of their width; a constant or constant gain is exact; a consequent read is
    within theta's bounds (theta is only ever written clamped, or 0). Each op's exact
    result interval is rounded like the hardware; if it lies in [lo, hi], its label is
    proven for this op. A label is proven when every op with that label is.

    Returns the box, the proven labels, and per label the union of its ops' exact
    (unnarrowed) result intervals.
    """
    spec = g.spec
    box: dict[tuple[int, str], tuple[int, int]] = {}
    proven: dict[str, bool] = {}
    exact: dict[str, tuple[int, int]] = {}

    def get(v: GVal) -> tuple[int, int]:
        return box[(v.node.id, v.port)]

    for node in g.nodes:
        k, f = node.kind, node.fmt
        if k == "const":
            box[(node.id, "y")] = (node.params["code"],) * 2
        elif k == "gain":
            codes = [int(c) for c in spec.gains[node.label]]
            box[(node.id, "y")] = _full(f) if runtime_gains else (min(codes), max(codes))
        elif k in ("input", "state"):
            box[(node.id, "y")] = _full(f)
        elif k == "rule_read":
            box[(node.id, "y")] = (f.lo_int, f.hi_int)
        elif k in ("mul", "add"):
            (alo, ahi), (blo, bhi) = (get(a) for a in node.args)
            if k == "mul":
                ends = [alo * blo, alo * bhi, ahi * blo, ahi * bhi]
            else:
                sa, sb = node.params["shift_a"], node.params["shift_b"]
                sign = -1 if node.params["subtract"] else 1
                ends = [(x << sa) + sign * (y << sb) for x in (alo, ahi) for y in (blo, bhi)]
            n = node.params["narrowing"]
            elo, ehi = exact.get(node.label, (min(ends), max(ends)))
            exact[node.label] = (min(elo, *ends), max(ehi, *ends))
            lo, hi = n.drop(min(ends)), n.drop(max(ends))  # both roundings are monotone
            proven[node.label] = proven.get(node.label, True) and n.lo <= lo and hi <= n.hi
            box[(node.id, "y")] = (max(lo, n.lo), min(hi, n.hi))
        elif k == "split":
            ulo, uhi = get(node.args[0])
            frac, top = node.params["frac"], node.params["count"] - 2
            ilo, ihi = min(ulo >> frac, top), min(uhi >> frac, top)
            box[(node.id, "index")] = (ilo, ihi)
            box[(node.id, "t")] = (min(0, ulo - (ilo << frac)),
                                   max((1 << frac) - 1, uhi - (top << frac)))
        elif k == "one_minus":
            tlo, thi = get(node.args[0])
            one = 1 << f.frac
            box[(node.id, "y")] = (one - thi, one - tlo)
        elif k == "select":
            (alo, ahi), (blo, bhi) = get(node.args[1]), get(node.args[2])
            box[(node.id, "y")] = (min(alo, blo), max(ahi, bhi))
        elif k in PRIMITIVES:  # a family's kind: its own interval
            box[(node.id, "y")] = PRIMITIVES[k].bound(node, [get(a) for a in node.args])
    return box, {label for label, ok in proven.items() if ok}, exact


def exact_ranges(spec: FixedSpec, gains: str = "runtime") -> dict[str, tuple[int, int]]:
    """Per label, the integer range of its ops' exact results before narrowing: a clamp
    need test only the bits this range leaves free (the rest are copies of the sign)."""
    return _analyse(record(spec), runtime_gains=gains == "runtime")[2]


def proven_labels(spec: FixedSpec, gains: str = "runtime") -> frozenset[str]:
    """Labels of the narrowings that need no saturation logic (see :func:`intervals`)."""
    return frozenset(intervals(record(spec), runtime_gains=gains == "runtime")[1])
