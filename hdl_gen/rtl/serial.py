"""The serial architecture: the datapath's op graph on a budget of hardware multipliers.

:func:`build` turns a :class:`hdl_gen.design.graph.Schedule` into RTL for the spec's n
joints (:attr:`~hdl_gen.design.fixed.FixedSpec.joints`). One pass runs one joint's sample
in ``schedule.length`` cycles; the joints follow each other (``jid`` 0 .. n - 1), so a
sample takes n passes.

- A small sequencer (``cyc`` within the pass, ``jid``) and ROMs indexed by
  ``cyc`` drive everything: every op's result register is enabled in the one
  cycle the schedule gave it, and each multiplier's operand multiplexers take
  their select bits from a ROM.
- Each multiplier starts one exact product per cycle into its product register
  (the MULT18X18SIO's P register); in the next cycle each way of narrowing its
  products (shift and bounds) has its own rounding-and-saturation stage, and
  each product's result register listens to its own stage. The narrowing
  primitives are those of every other architecture, so the bits are the same.
- Inputs, gains and the state registers of the current joint are picked by
  ``jid``; the consequents of each estimator live in one RAM (every joint's
  rules, joint j's from ``j * rules``), with one read and one write per cycle, as the
  schedule allows.

Every cycle count comes from the schedule; :func:`latency_cycles` is the one
formula the report and the tests use.
"""

from __future__ import annotations

from collections import defaultdict

from myhdl import Signal, always, always_comb, block, intbv

from hdl_gen.design.families import PRIMITIVES
from hdl_gen.design.graph import GVal, Node, Schedule, _mul_signature
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.rtl import primitives as p


def latency_cycles(sched: Schedule) -> int:
    """Cycles from the start edge to ``valid``: one pass per joint (``valid`` is
    registered in the last cycle of the last pass, as the last joint's torque is)."""
    return sched.graph.spec.joints * sched.length


def clear_depth(spec) -> int:
    """Words of each estimator's consequent RAM (the reset sweep's length)."""
    if not spec.estimators:
        return 0
    return spec.joints * spec.rules


@block
def rom(addr, out, table: tuple):
    """out = table[addr] (a constant table: a case statement, or LUTs)."""
    @always_comb
    def lookup():
        out.next = table[addr]

    return lookup


@block
def sequencer(clk, reset, load, running, cyc, jid, done, last: int, joints: int):
    """cyc counts 0..last within a pass; jid counts the passes 0..joints - 1; done in the
    last cycle."""
    @always(clk.posedge)
    def count():
        if reset:
            running.next = 0
            cyc.next = 0
            jid.next = 0
        elif load:
            running.next = 1
            cyc.next = 0
            jid.next = 0
        elif running:
            if cyc == last:
                cyc.next = 0
                if jid == joints - 1:
                    running.next = 0
                    jid.next = 0
                else:
                    jid.next = jid + 1
            else:
                cyc.next = cyc + 1

    @always_comb
    def finish():
        done.next = running and cyc == last and jid == joints - 1

    return count, finish


def _width(x) -> int:
    return max(abs(x), 1).bit_length() + 1 if isinstance(x, int) else len(x)


class SerialBuilder:
    """Collects the primitives of one serial design (see the module docstring)."""

    def __init__(self, sched: Schedule, clk, reset, load, inputs, gains, clearing,
                 clear_addr, proven: frozenset = frozenset(),
                 exact: dict | None = None) -> None:
        self.s, self.g = sched, sched.graph
        self.proven = proven  # labels whose narrowing needs no clamp (the range proof)
        self.exact = exact or {}  # label -> the range proof's bound on its exact result
        self.spec = self.g.spec
        self.clk, self.reset = clk, reset
        self.insts: list = []
        self.register_bits = 0
        self.running = Signal(bool(0))
        self.cyc = Signal(intbv(0, min=0, max=max(sched.length, 2)))
        self.joints = self.spec.joints
        self.jid = Signal(intbv(0, min=0, max=p.joint_counter_max(self.joints)))
        self.done = Signal(bool(0))
        self._inst(sequencer, clk, reset, load, self.running, self.cyc, self.jid,
                   self.done, sched.length - 1, self.joints)
        self.clearing, self.clear_addr = clearing, clear_addr
        self._inputs, self._gains = inputs, gains
        self._enables: dict[int, object] = {}
        self._value: dict[tuple[int, str], object] = {}   # (node id, port) -> signal or int
        self._state: dict[str, list] = {}
        self.counts: dict[str, int] = defaultdict(int)

    def _inst(self, fn, *args) -> None:
        """Record a primitive; :func:`hdl_gen.rtl.top.realize` instantiates it in a block."""
        self.insts.append((fn, args))

    # --- control ------------------------------------------------------------------------
    def enable(self, t: int):
        if t not in self._enables:
            en = Signal(bool(0))
            self._inst(p.match_enable, self.running, self.cyc, en, t)
            self._enables[t] = en
        return self._enables[t]

    def rom_bits(self, table: list[int]) -> list:
        """Select bits (LSB first) of a per-cycle index table, each from its own ROM."""
        bits = []
        for k in range(max(max(table, default=0).bit_length(), 1)):
            column = tuple((v >> k) & 1 for v in table)
            b = Signal(bool(0))
            self._inst(rom, self.cyc, b, column)
            bits.append(b)
        return bits

    def mux(self, leaves: list, table: list[int]):
        """The leaf ``table[cyc]`` through a tree of 2:1 multiplexers (leaves: signals/ints)."""
        if len(leaves) == 1:
            return leaves[0]
        bits = self.rom_bits(table)
        width = max(_width(x) for x in leaves)
        signed_out = any(isinstance(x, int) or x.min < 0 for x in leaves)
        level = list(leaves)
        for bit in bits:
            nxt = []
            for i in range(0, len(level), 2):
                if i + 1 == len(level):
                    nxt.append(level[i])
                    continue
                y = p.signed(width) if signed_out else Signal(intbv(0, min=0, max=1 << width))
                self._inst(p.select, bit, level[i + 1], level[i], y)
                self.counts["operand mux bits"] += width
                nxt.append(y)
            level = nxt
        return level[0]

    # --- values -------------------------------------------------------------------------
    def value(self, v: GVal):
        """The signal (or int) that holds ``v`` while it is live."""
        node = v.node
        key = (node.id, v.port)
        if key in self._value:
            return self._value[key]
        if node.kind == "const":
            out = node.params["code"]
        elif node.kind == "input":
            out = self._pick(self._inputs[node.label], v.fmt.width)
        elif node.kind == "gain":
            out = self._pick(self._gains[node.label], v.fmt.width)
        elif node.kind == "state":
            out = self._pick(self.state_registers(node.label, v.fmt), v.fmt.width)
        else:
            raise AssertionError(f"{node.kind} {node.label} used before it is built")
        self._value[key] = out
        return out

    def _pick(self, per_joint: list, width: int):
        if len(per_joint) == 1 or (all(isinstance(x, int) for x in per_joint)
                                   and len(set(per_joint)) == 1):
            return per_joint[0]
        y = p.signed(width)
        for item in p.pick(self.jid, per_joint, y):
            self._inst(item[0], *item[1])
        return y

    def state_registers(self, name: str, fmt) -> list:
        if name not in self._state:
            self._state[name] = [p.signed(fmt.width) for _ in range(self.joints)]
            self.register_bits += self.joints * fmt.width
            self.counts["state register bits"] += self.joints * fmt.width
        return self._state[name]

    def _declare(self, node: Node) -> None:
        """The result register(s) of an op, before any logic: ops read them in any order."""
        if node.kind == "split":
            count = node.params["count"]
            self._value[(node.id, "index")] = Signal(intbv(0, min=-count, max=count))
            self._value[(node.id, "t")] = p.signed(node.fmt.width)
        else:
            self._value[(node.id, "y")] = p.signed(node.fmt.width)

    def _known(self, users: list[Node]) -> tuple[int, int] | None:
        """The range proof's bound on the exact result of every op in ``users``."""
        ranges = [self.exact.get(node.label) for node in users]
        if not ranges or None in ranges:
            return None
        return min(lo for lo, _ in ranges), max(hi for _, hi in ranges)

    def result(self, node: Node, port: str, d, t: int) -> None:
        """Drive the result register of ``node`` from ``d``, enabled in cycle t."""
        q = self._value[(node.id, port)]
        self._inst(p.enable_register, self.clk, self.enable(t), d, q)
        self.register_bits += len(q)
        self.counts["result register bits"] += len(q)

    # --- ops ----------------------------------------------------------------------------
    def build(self) -> None:
        order = sorted((n for n in self.g.nodes if n.id in self.s.cycle),
                       key=lambda n: (self.s.cycle[n.id], n.id))
        for node in order:
            self._declare(node)
        muls = [n for n in order if n.kind == "mul"]
        for unit in range(self.s.multipliers):
            self._multiplier(unit, [n for n in muls if self.s.unit[n.id] == unit])
        rams = defaultdict(list)
        for node in order:
            t = self.s.cycle[node.id]
            if node.kind == "mul":
                continue
            if node.kind == "rule_read":
                rams[node.params["bank"]].append(node)
                continue
            self._dedicated(node, t)
        for bank in sorted(set(rams) | {e.name for e in self.g.effects
                                          if e.kind == "rule_write"}):
            self._ram(bank, rams[bank])
        self._effects()

    def _multiplier(self, unit: int, nodes: list[Node]) -> None:
        """One hardware multiplier: operand muxes, the product, a narrowing per variant."""
        if not nodes:
            return
        length = self.s.length
        leaves_a, leaves_b, sel_a, sel_b = [], [], [0] * length, [0] * length
        for node in nodes:
            t = self.s.cycle[node.id]
            for leaves, sel, arg in ((leaves_a, sel_a, node.args[0]),
                                     (leaves_b, sel_b, node.args[1])):
                x = self.value(arg)
                index = next((i for i, y in enumerate(leaves) if y is x), None)
                if index is None:
                    leaves.append(x)
                    index = len(leaves) - 1
                sel[t] = index
        a, b = self.mux(leaves_a, sel_a), self.mux(leaves_b, sel_b)
        if isinstance(a, int):
            a, b = b, a
        product, held = p.signed(_width(a) + _width(b)), p.signed(_width(a) + _width(b))
        self._inst(product_of, a, b, product)
        # the product register (the MULT18X18SIO's own P register): the multiplier and
        # the rounding carry chain are in different cycles
        self._inst(p.register, self.clk, product, held)
        self.register_bits += len(held)
        self.counts["multipliers"] += 1
        self.counts["product register bits"] += len(held)
        # one narrowing per variant, its clamp bounded by all its users' ranges (it is
        # read only in its users' cycles, where the product is theirs)
        groups: dict[tuple, list[Node]] = {}
        for node in nodes:
            groups.setdefault((*_mul_signature(node), node.label not in self.proven),
                              []).append(node)
        for sig, users in groups.items():
            n, saturate = users[0].params["narrowing"], sig[-1]
            y = p.signed(users[0].fmt.width)
            self._inst(p.narrow, held, y, n.shift, n.lo, n.hi, saturate, True, n.floor,
                       self._known(users))
            self.counts["narrowing variants"] += 1
            for node in users:
                self.result(node, "y", y, self.s.cycle[node.id] + 1)

    def _dedicated(self, node: Node, t: int) -> None:
        """An op with its own hardware: its operands are result registers or sources."""
        args = [self.value(a) for a in node.args]
        if node.kind == "add":
            n = node.params["narrowing"]
            sa, sb = node.params["shift_a"], node.params["shift_b"]
            y = p.signed(node.fmt.width)
            x0, x1 = args
            saturate = node.label not in self.proven
            known = self._known([node])
            if isinstance(x0, int):  # c - x
                self._inst(p.add, x1, x0, y, sb, sa, True, n.shift, n.lo, n.hi, True, saturate,
                           n.floor, known)
            else:
                self._inst(p.add, x0, x1, y, sa, sb, node.params["subtract"], n.shift,
                           n.lo, n.hi, False, saturate, n.floor, known)
            self.counts["adders"] += 1
            self.result(node, "y", y, t)
        elif node.kind == "split":
            count = node.params["count"]
            index = Signal(intbv(0, min=-count, max=count))
            tt = p.signed(node.fmt.width)
            self._inst(p.split, args[0], index, tt, node.params["frac"], count - 2)
            self.counts["adders"] += 1
            self.result(node, "index", index, t)
            self.result(node, "t", tt, t)
        elif node.kind == "one_minus":
            y = p.signed(node.fmt.width)
            self._inst(p.const_minus, 1 << node.fmt.frac, args[0], y)
            self.counts["adders"] += 1
            self.result(node, "y", y, t)
        elif node.kind == "select":
            y = p.signed(node.fmt.width)
            self._inst(p.select, args[0], args[1], args[2], y)
            self.counts["muxes"] += 1
            self.result(node, "y", y, t)
        elif node.kind in PRIMITIVES:  # a family's kind (hdl_gen.design.families)
            PRIMITIVES[node.kind].serial(self, node, args, t)
        else:
            raise AssertionError(node.kind)

    def _address(self, bank: str, iq, ix, corner) -> Signal:
        spec = self.spec
        nx, rules = spec.partitions[bank].n, spec.rules
        depth = self.joints * rules
        address = Signal(intbv(0, min=0, max=depth))
        self._inst(rule_address, self.value(iq), self.value(ix), self.jid, address, nx,
                   rules, corner[0] * nx + corner[1], self.joints)
        self.counts["adders"] += 1
        return address

    def _offset(self, base, table: list[int]):
        """base + table[cyc] (a corner's offset within the rule grid)."""
        if not any(table):
            return base
        offset = Signal(intbv(0, min=0, max=max(table) + 1))
        self._inst(rom, self.cyc, offset, tuple(table))
        out = Signal(intbv(0, min=0, max=base.max))
        self._inst(add_offset, base, offset, out)
        self.counts["adders"] += 1
        return out

    def _ram(self, bank: str, reads: list[Node]) -> None:
        """One estimator's consequents: a RAM of every joint's rules, one read and one
        write per cycle, the reset sweep on the write port."""
        fmt = self.spec.formats["theta"]
        length = self.s.length
        depth = self.joints * self.spec.rules
        writes = [(e, c) for e, c in zip(self.g.effects, self.s.effect_cycle, strict=True)
                  if e.kind == "rule_write" and e.name == bank]
        indices = {(a.node.id, a.port) for n in reads for a in n.args} | \
            {(a.node.id, a.port) for e, _ in writes for a in e.args}
        wd_leaves, w_sel, w_on = [], [0] * length, [0] * length
        for e, c in writes:
            wd_leaves.append(self.value(e.value))
            w_sel[c], w_on[c] = len(wd_leaves) - 1, 1
        if len(indices) == 2:  # one (iq, ix) pair: one address, plus each corner's offset
            nx = self.spec.partitions[bank].n
            iq, ix = reads[0].args if reads else writes[0][0].args
            common = self._address(bank, iq, ix, (0, 0))
            ra_off, wa_off = [0] * length, [0] * length
            for node in reads:
                c0, c1 = node.params["corner"]
                ra_off[self.s.cycle[node.id]] = c0 * nx + c1
            for e, c in writes:
                c0, c1 = e.params["corner"]
                wa_off[c] = c0 * nx + c1
            ra, wa = self._offset(common, ra_off), self._offset(common, wa_off)
        else:
            ra_leaves, ra_sel, wa_leaves = [], [0] * length, []
            for node in reads:
                ra_leaves.append(self._address(bank, *node.args, node.params["corner"]))
                ra_sel[self.s.cycle[node.id]] = len(ra_leaves) - 1
            for e, _ in writes:
                wa_leaves.append(self._address(bank, *e.args, e.params["corner"]))
            ra, wa = self.mux(ra_leaves, ra_sel), self.mux(wa_leaves, w_sel)
        wd = self.mux(wd_leaves, w_sel)
        on = self.rom_bits(w_on)[0]
        we_in = Signal(bool(0))
        self._inst(both_of, self.running, on, we_in)
        rd = p.signed(fmt.width)
        we, waddr, wdata = Signal(bool(0)), Signal(intbv(0, min=0, max=depth)), \
            p.signed(fmt.width)
        self._inst(p.ram_write_port, self.clearing, self.clear_addr, we_in, wa, wd, we,
                                           waddr, wdata)
        self._inst(p.ram, self.clk, depth, -fmt.max_int - 1, fmt.max_int + 1, ra, rd,
                                we, waddr, wdata)
        self.counts["consequent memory bits"] += depth * fmt.width
        for node in reads:  # the capture register, one cycle after the read
            self.result(node, "y", rd, self.s.cycle[node.id] + 1)

    def _effects(self) -> None:
        self.taus = None
        for e, t in zip(self.g.effects, self.s.effect_cycle, strict=True):
            if e.kind == "update":
                regs = self.state_registers(e.name, e.value.fmt)
                d = self.value(e.value)
                for j in range(self.joints):
                    we = Signal(bool(0))
                    self._inst(p.match_enable, self.enable(t), self.jid, we, j)
                    self._inst(p.state_register, self.clk, self.reset, we, d, regs[j])
            elif e.kind == "output" and e.name == "tau":
                self.tau_value, self.tau_cycle = self.value(e.value), t

    def outputs(self, taus: list) -> None:
        """The torque registers: joint j's takes the result in the last cycle of its pass."""
        for j in range(self.joints):
            we = Signal(bool(0))
            self._inst(p.match_enable, self.enable(self.tau_cycle), self.jid, we, j)
            self._inst(p.state_register, self.clk, self.reset, we, self.tau_value,
                                               taus[j])


@block
def product_of(a, b, y):
    @always_comb
    def mul():
        y.next = a * b

    return mul


@block
def both_of(a, b, y):
    @always_comb
    def both():
        y.next = a and b

    return both


@block
def rule_address(iq, ix, jid, address, nx: int, rules: int, offset: int, joints: int):
    """address = jid * rules + iq * nx + ix + offset, with the joint's base and the row's
    start from tables (no multiplier for synthesis to map a DSP block to; and one
    expression of mixed signedness converts with too narrow a product in MyHDL's VHDL)."""
    bases = tuple(j * rules for j in range(joints)) + (0,) * (jid.max - joints)
    rows = tuple(i * nx for i in range(iq.max))  # a set index is never negative
    width = (joints * rules).bit_length() + 2
    base = p.signed(width)
    row = p.signed(width)
    local = p.signed(width)

    @always_comb
    def joint_base():
        base.next = bases[jid]

    @always_comb
    def row_start():
        row.next = rows[iq]

    @always_comb
    def within():
        local.next = row + ix + offset

    @always_comb
    def total():
        address.next = base + local

    return joint_base, row_start, within, total


@block
def add_offset(base, offset, out):
    """out = base + offset (unsigned; the schedule keeps it inside the RAM)."""
    @always_comb
    def total():
        out.next = base + offset

    return total
