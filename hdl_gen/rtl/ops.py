"""The RTL: :func:`hdl_gen.design.datapath.joint_datapath` elaborated on MyHDL signals.

:class:`MyHDLOps` builds one hardware datapath: each op becomes a primitive of
:mod:`hdl_gen.rtl.primitives`. It tracks the pipeline stage of every value and
balances the paths: an operand from an earlier stage goes through delay
registers, so any op sees operands of one sample. The ``pipeline`` setting
decides which ops end with a register: none, every multiplier, every op, or
(deep) also every raw product. Consequent RAMs and (shared architecture)
per-joint state have synchronous reads, which are stage boundaries too.

The top level for the spec's joints is :func:`hdl_gen.rtl.top.controller_block`.
"""

from __future__ import annotations

from dataclasses import dataclass

from myhdl import Signal, intbv

from hdl_gen.design.datapath import CORNERS, FuzzyRuleOps, Ops
from hdl_gen.design.fixed import FixedSpec, QFormat
from hdl_gen.design.sqrt import MyHDLSqrt
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.rtl import primitives as p


@dataclass
class Val:
    """A value in the RTL: a signal (or an int constant), its format and its stage.

    ``stage`` is None for constants and gains, which are valid at every stage.
    """

    sig: object
    fmt: QFormat
    stage: int | None
    gain: str | None = None
    comb: bool = False  # the output of an op without a register after it


def _stage(*values) -> int:
    return max((v.stage for v in values if v.stage is not None), default=0)


class MyHDLOps(Ops, FuzzyRuleOps, MyHDLSqrt):
    """The hardware backend of :class:`~hdl_gen.design.datapath.Ops`.

    Parameters
    ----------
    spec : FixedSpec
    clk, reset : Signal
    inputs : name -> Signal at stage 0
    valid0 : Signal, 1 while a joint's inputs are at stage 0
    jid : Signal (stage 0) or int
        The joint at stage 0 (shared), or 0.
    joints : int
        Joints served by this datapath: 1 (parallel) or all of them (shared).
    gains : name -> list of one Signal/int per joint served
    pipeline : {"none", "multipliers", "all", "deep"}
    stable : bool
        Values stay put until the next sample (held inputs, no state): no delay
        registers balance the paths.
    """

    def __init__(self, spec: FixedSpec, clk, reset, inputs, valid0, jid, joints: int,
                 gains, pipeline: str, clear=None, clear_addr=None,
                 proven: frozenset = frozenset(), stable: bool = False,
                 exact: dict | None = None) -> None:
        super().__init__(spec)
        # stable: one sample in flight, held inputs, no state: a value, once computed,
        # stays until the next sample, so a later stage reads it without delay registers
        self.stable = stable
        self.proven = proven  # labels whose narrowing needs no clamp (the range proof)
        self.exact = exact or {}  # label -> the range proof's bound on its exact result
        self.clk, self.reset = clk, reset
        self.clear, self.clear_addr = clear, clear_addr  # the memories' reset sweep
        self.clear_depth = 0
        self.input_sigs, self.gain_sources = inputs, gains
        self.jid, self.joints, self.pipeline = jid, joints, pipeline
        self.instances: list = []
        self.register_bits = 0
        self._chains: dict[int, list] = {}
        self._valid0 = valid0
        self._gain_mux: dict[tuple[str, int], object] = {}
        self._operand_regs: dict[int, Val] = {}  # id(signal) -> its operand register
        # recorded while the datapath runs, instantiated by finish()
        self._state_reads: dict[str, tuple] = {}    # name -> (format, data, address)
        self._state_writes: dict[str, Val] = {}     # name -> new value
        self._rule_reads: dict[str, dict] = {}      # bank -> corner -> (iq, ix, data)
        self._rule_writes: dict[str, dict] = {}     # bank -> corner -> new value
        self.outputs: dict[str, Val] = {}

    def _inst(self, fn, *args) -> None:
        """Record a primitive; :func:`realize` instantiates it inside a block (MyHDL
        accepts sub-blocks only when they are called from a block function's body)."""
        self.instances.append((fn, args))

    # --- stages -------------------------------------------------------------------------
    def at(self, v: Val, stage: int):
        """v's signal as seen at ``stage`` (through delay registers if needed)."""
        if v.stage is None:
            if v.gain is not None and self.joints > 1:
                return self._shared_gain(v, stage)
            return v.sig
        if self.stable:
            if stage < v.stage:
                raise AssertionError(f"value of stage {v.stage} needed at stage {stage}")
            return v.sig
        return self._delayed(v.sig, v.stage, stage)

    def _delayed(self, sig, from_stage: int, stage: int, reset: bool = False):
        if stage < from_stage:
            raise AssertionError(f"value of stage {from_stage} needed at stage {stage}")
        chain = self._chains.setdefault(id(sig), [sig])
        while len(chain) <= stage - from_stage:
            nxt = Signal(intbv(0, min=sig.min, max=sig.max)) if sig.min is not None \
                else Signal(bool(0))
            self._inst(p.reset_register, self.clk, self.reset, chain[-1], nxt) if reset \
                else self._inst(p.register, self.clk, chain[-1], nxt)
            self.register_bits += len(nxt)
            self._count("delay register bits", len(nxt))
            chain.append(nxt)
        return chain[stage - from_stage]

    def valid_at(self, stage: int):
        return self._delayed(self._valid0, 0, stage, reset=True)

    def jid_at(self, stage: int):
        return self.jid if isinstance(self.jid, int) else self._delayed(self.jid, 0, stage)

    def _shared_gain(self, v: Val, stage: int):
        key = (v.gain, stage)
        if key not in self._gain_mux:
            y = p.signed(v.fmt.width)
            x = self.gain_sources[v.gain]
            for item in p.pick(self.jid_at(stage), x, y):
                self._inst(item[0], *item[1])
            self._count("muxes")
            self._gain_mux[key] = y
        return self._gain_mux[key]

    def _result(self, fmt: QFormat, stage: int, registered: bool, build,
                inner_stages: int = 0) -> Val:
        """The op's output signal; ``inner_stages`` registers inside the primitive."""
        y = p.signed(fmt.width)
        self._inst(*build(y))
        stage += inner_stages
        if not registered:
            return Val(y, fmt, stage, comb=True)
        r = p.signed(fmt.width)
        self._inst(p.register, self.clk, y, r)
        self.register_bits += fmt.width
        self._count("pipeline register bits", fmt.width)
        return Val(r, fmt, stage + 1)

    def _reg_after(self, kind: str) -> bool:
        return self.pipeline in ("all", "deep") or (self.pipeline in ("multipliers", "operands")
                                                    and kind == "mul")

    def _operand_register(self, v: Val) -> Val:
        """``operands`` pipeline: a multiplier operand that logic computed in its own
        stage goes through a register first (where the MULT18X18SIO has its A and B
        registers); one register per value, however many multipliers read it."""
        if self.pipeline != "operands" or not v.comb:
            return v
        if id(v.sig) not in self._operand_regs:
            r = p.signed(v.fmt.width)
            self._inst(p.register, self.clk, v.sig, r)
            self.register_bits += v.fmt.width
            self._count("pipeline register bits", v.fmt.width)
            self._operand_regs[id(v.sig)] = Val(r, v.fmt, v.stage + 1)
        return self._operand_regs[id(v.sig)]

    # --- ops --------------------------------------------------------------------------------
    def _is_const(self, v) -> bool:
        """A Python int: a constant, or a gain baked in (``gains: constant``, parallel)."""
        return isinstance(v.sig, int) and v.stage is None

    def _operand(self, v: Val, stage: int):
        return v.sig if self._is_const(v) else self.at(v, stage)

    def _mul(self, a, b, n, fmt, label):
        if self._is_const(a):
            a, b = b, a
        a, b = self._operand_register(a), self._operand_register(b)
        st = _stage(a, b)
        x, y = self._operand(a, st), self._operand(b, st)
        if self.pipeline == "deep":  # a register on the raw product too
            held = a.fmt.width + (max(abs(b.sig), 1).bit_length() + 1 if self._is_const(b)
                                  else b.fmt.width)
            self.register_bits += held
            self._count("pipeline register bits", held)
            return self._result(fmt, st, True, lambda out: (p.multiply_registered, self.clk,
                                                            x, y, out, n.shift, n.lo, n.hi,
                                                            label not in self.proven,
                                                            n.floor, self.exact.get(label)),
                                inner_stages=1)
        return self._result(fmt, st, self._reg_after("mul"),
                            lambda out: (p.multiply, x, y, out, n.shift, n.lo, n.hi,
                                         label not in self.proven, n.floor,
                                         self.exact.get(label)))

    def _add(self, a, b, sa, sb, subtract, n, fmt, label):
        st = _stage(a, b)
        if self._is_const(a):  # c - b: rewrite as -(b - c) is not exact; use c - b directly
            assert subtract, "a constant first operand only appears in c - x"
            x, c = self.at(b, st), a.sig << sa
            return self._result(fmt, st, self._reg_after("add"),
                                lambda out: _const_sub(c, x, sb, out, n,
                                                       label not in self.proven,
                                                       self.exact.get(label)))
        x, y = self._operand(a, st), self._operand(b, st)
        # held inputs, pipeline multipliers or operands: a difference of two input ports
        # ends in a register, where the input registers would be, so no input path is
        # longer than one subtraction
        first = (self.stable and self.pipeline in ("multipliers", "operands")
                 and all(v.stage == 0 and not v.comb for v in (a, b)))
        return self._result(fmt, st, self._reg_after("add") or first,
                            lambda out: (p.add, x, y, out, sa, sb, subtract, n.shift, n.lo, n.hi,
                                         False, label not in self.proven, n.floor,
                                         self.exact.get(label)))

    def _split(self, u, count, t_fmt, label):
        st = _stage(u)
        index = Signal(intbv(0, min=-count, max=count))
        t = p.signed(t_fmt.width)
        self._inst(p.split, self.at(u, st), index, t, u.fmt.frac, count - 2)
        if not self._reg_after("split"):
            return Val(index, QFormat(len(index), 0), st), Val(t, t_fmt, st)
        ri, rt = Signal(intbv(0, min=-count, max=count)), p.signed(t_fmt.width)
        self._inst(p.register, self.clk, index, ri)
        self._inst(p.register, self.clk, t, rt)
        self.register_bits += len(ri) + len(rt)
        self._count("pipeline register bits", len(ri) + len(rt))
        return Val(ri, QFormat(len(ri), 0), st + 1), Val(rt, t_fmt, st + 1)

    def _one_minus(self, t, label):
        st = _stage(t)
        x = self.at(t, st)
        return self._result(t.fmt, st, self._reg_after("add"),
                            lambda out: (p.const_minus, 1 << t.fmt.frac, x, out))

    def _select(self, flag, a, b, label):
        st = _stage(flag, a, b)
        f, x, y = self.at(flag, st), self._operand(a, st), self._operand(b, st)
        return self._result(a.fmt, st, self._reg_after("select"),
                            lambda out: (p.select, f, x, y, out))

    def _input(self, name, fmt):
        return Val(self.input_sigs[name], fmt, 0)

    def _gain(self, name, fmt):
        src = self.gain_sources[name]
        if self.joints == 1:
            return Val(src[0], fmt, None, gain=name)
        return Val(None, fmt, None, gain=name)

    def _const(self, code, fmt):
        return Val(code, fmt, None)

    # --- state ------------------------------------------------------------------------------
    def _state(self, name, fmt):
        rd = p.signed(fmt.width)
        if self.joints == 1:  # a plain register: its value is the last sample's
            self._state_reads[name] = (fmt, rd, None)
            return Val(rd, fmt, 0)
        self._state_reads[name] = (fmt, rd, self.jid_at(0))
        return Val(rd, fmt, 1)  # synchronous read

    def _update(self, name, value):
        self._state_writes[name] = value

    def _rule_read(self, bank, iq, ix, corner, fmt):
        rd = p.signed(fmt.width)  # driven in finish(), through the bank crossbar
        self._rule_reads.setdefault(bank, {})[corner] = (iq, ix, rd)
        return Val(rd, fmt, _stage(iq, ix) + 1)  # synchronous read

    def _rule_write(self, bank, iq, ix, corner, value):
        self._rule_writes.setdefault(bank, {})[corner] = value

    def _output(self, name, value):
        self.outputs[name] = value

    # --- memories, once every read and write is known ------------------------------------
    def finish(self) -> None:
        """Instantiate the state registers and consequent memories."""
        with self.block("state and memories"):
            for name, (fmt, data, address) in self._state_reads.items():
                self._state_memory(fmt, data, address, self._state_writes[name])
            for bank, reads in self._rule_reads.items():
                self._rule_memory(bank, reads, self._rule_writes[bank])

    def _state_memory(self, fmt: QFormat, rd, address, value: Val):
        st = value.stage if value.stage is not None else 0
        data = self._operand(value, st)  # a signal, or an int constant (primed = 1)
        we = self.valid_at(st)
        if self.joints == 1:
            self._inst(p.state_register, self.clk, self.reset, we, data, rd)
        else:
            self._inst(p.memory1, self.clk, self.reset, self.joints, -fmt.max_int - 1,
                       fmt.max_int + 1, address, rd, we, self.jid_at(st), data)
        self.register_bits += fmt.width * self.joints
        self._count("state register bits", fmt.width * self.joints)

    def _rule_memory(self, bank, reads, writes):
        """The consequents of one estimator in four banks by rule parity.

        Rule (a, b) lives in bank (a % 2, b % 2), so the four active rules are
        always in four different banks: each bank is a plain one-read,
        one-write RAM, and a crossbar steers banks to corners and back.
        """
        fmt = self.spec.formats["theta"]
        iq, ix, _ = reads[CORNERS[0]]
        st_r = _stage(iq, ix)
        st_w = max(v.stage for v in writes.values())  # one write enable for the four
        nq, nx = self.spec.partitions["q"].n, self.spec.partitions[bank].n
        rows, columns = (nq + 1) // 2, (nx + 1) // 2
        depth = rows * columns * self.joints
        parity = {}
        for name, v in (("i", iq), ("j", ix)):
            bit = Signal(bool(0))
            self._inst(p.low_bit, self.at(v, st_r), bit)
            parity[name] = Val(bit, QFormat(2, 0), st_r)
        data = {}
        for pa, pb in CORNERS:
            ra = Signal(intbv(0, min=0, max=depth))
            wa = Signal(intbv(0, min=0, max=depth))
            for address, stage in ((ra, st_r), (wa, st_w)):
                self._inst(p.bank_address, self.at(iq, stage), self.at(ix, stage),
                           self.jid_at(stage), address, 1 - pa, 1 - pb, columns,
                           rows * columns)
            self._count("adders", 2)
            data[(pa, pb)] = p.signed(fmt.width)
            wdata = p.signed(fmt.width)
            self._inst(p.cross4, self.at(parity["i"], st_w), self.at(parity["j"], st_w),
                       *[self.at(writes[c], st_w) for c in CORNERS], wdata,
                       bool(pa), bool(pb))
            we, waddr, wd = Signal(bool(0)), Signal(intbv(0, min=0, max=depth)), \
                p.signed(fmt.width)
            self._inst(p.ram_write_port, self.clear, self.clear_addr, self.valid_at(st_w), wa,
                       wdata, we, waddr, wd)
            self._inst(p.ram, self.clk, depth, -fmt.max_int - 1, fmt.max_int + 1, ra,
                       data[(pa, pb)], we, waddr, wd)
            self._count("muxes", 2)
        for corner in CORNERS:
            self._inst(p.cross4, self.at(parity["i"], st_r + 1), self.at(parity["j"], st_r + 1),
                       *[data[c] for c in CORNERS], reads[corner][2],
                       bool(corner[0]), bool(corner[1]))
            self._count("muxes")
        self.clear_depth = max(self.clear_depth, depth)
        self.register_bits += 4 * depth * fmt.width
        self._count("consequent memory bits", 4 * depth * fmt.width)


def _const_sub(c: int, x, shift_x: int, out, n, saturate: bool = True, known=None):
    """out = narrow(c - (x << shift_x)) for an int c."""
    return (p.add, x, c, out, shift_x, 0, True, n.shift, n.lo, n.hi, True, saturate, n.floor,
            known)
