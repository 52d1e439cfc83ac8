"""The top level for n joints: input registers, gains, sequencing, outputs.

The controller instantiates one :class:`~hdl_gen.rtl.ops.MyHDLOps` datapath per
joint (``parallel``), one shared by the joints on consecutive cycles (``shared``), or
the op graph scheduled onto a few multipliers, one joint after the other (``serial``,
:mod:`hdl_gen.rtl.serial`); it runs :func:`hdl_gen.design.datapath.joint_datapath` on
it, and adds the start/ready/valid handshake, the gain write port and the clearing
sweep of the consequent RAMs. :data:`INTERFACE` documents the ports.

MyHDL names a converted design's ports after its top function's parameters, so the
top's signature must list every port: :func:`controller_block` writes it for the
spec's joints and the law's inputs (``q_0 .. q_{n-1}``, ..., ``tau_0 .. tau_{n-1}``)
into the one body, :func:`_controller`, and compiles that (its source registered with
:mod:`linecache`, where MyHDL's converter reads it).
"""

from __future__ import annotations

import functools
import inspect
import linecache

from myhdl import ResetSignal, Signal, always, always_comb, block, intbv

from hdl_gen.design import graph  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.design.datapath import INPUTS
from hdl_gen.design.fixed import FixedSpec
from hdl_gen.design.regmap import gain_address_bound, gain_stride
from hdl_gen.rtl import primitives as p
from hdl_gen.rtl import serial
from hdl_gen.rtl.ops import MyHDLOps

ENTITY = "pumactl_controller"  # the name of the exported design (VHDL entity, Verilog module)

INTERFACE = """\
clk        in   1      rising-edge clock
reset      in   1      synchronous, active high: clears the state, loads the configured
                       gains, and starts the sweep that writes 0 into the consequent RAMs
                       (one word per cycle; ready stays 0 until it ends)
start      in   1      sampled when ready = 1: the inputs are registered and a control
                       sample begins (hdl.inputs: held: there are no input registers,
                       and the host holds the inputs from start until valid)
ready      out  1      1 when a start is accepted (no sample in flight)
valid      out  1      a one-cycle pulse when tau_0..n-1 hold the new torques (they
                       stay until the next sample's valid)
q_j, q_d_j           in  position, reference position (format q)
qd_j, qd_d_j         in  velocity, reference velocity (format qd)
qdd_d_j              in  reference acceleration (format qdd)
tau_j                out torque (format tau)
gain_we, gain_addr, gain_data   in  gain write port (runtime gains only): when gain_we = 1
                       at a rising edge, gain register gain_addr = stride * gain + joint
                       takes gain_data (stride: the joint count's next power of two, at
                       least 4). The datapath reads a copy taken when a sample is
                       accepted: a write during a sample, or on its accepting edge,
                       lands after it
"""


@block
def realize(items):
    """Instantiate recorded primitives ``(block function, args)``."""
    insts = []
    for fn, args in items:
        insts.append(fn(*args))
    return insts


@block
def handshake(clk, reset, load, done, busy, valid):
    """busy from the accepted start to done; valid one cycle after done."""
    @always(clk.posedge)
    def control():
        if reset:
            busy.next = 0
            valid.next = 0
        else:
            valid.next = done
            if load:
                busy.next = 1
            elif done:
                busy.next = 0

    return control


def initiation_interval(latency: int) -> int:
    """Cycles between two accepted samples with ``start`` held high: :func:`handshake`
    clears ``busy`` on the edge where ``valid`` rises, so ``ready`` (not busy) is high
    from the next cycle and the next sample is accepted one edge later."""
    return latency + 1


@block
def gain_register(clk, reset, we, addr, data, load, q, used, address: int, code: int):
    """One runtime gain: ``q`` takes every write, ``used`` (what the datapath reads) takes
    ``q`` when a sample is accepted, so a write lands before or after a sample, never
    during it (a write on the accepting edge itself lands after that sample). ``used``
    is a plain clock-enabled copy: no multiplexer, so no LUT per bit."""
    @always(clk.posedge)
    def reg():
        if reset:
            q.next = code
            used.next = code
        else:
            if we and addr == address:
                q.next = data
            if load:
                used.next = q

    return reg


def port_names(spec: FixedSpec) -> list[str]:
    """The data ports of the controller, in order: the law's inputs, per joint. The
    top's body reads the five of the fuzzy SMC's table (q, q_d, qd, qd_d, qdd_d), so a
    law must take those (it may leave some unread)."""
    if tuple(spec.law.inputs) != INPUTS:
        raise ValueError(f"the {spec.law.name} datapath takes the inputs "
                         f"{list(spec.law.inputs)}; the RTL top takes {list(INPUTS)}")
    return [f"{name}_{j}" for name in spec.law.inputs for j in range(spec.joints)]


def output_names(spec: FixedSpec) -> list[str]:
    """The torque ports, joint by joint."""
    return [f"tau_{j}" for j in range(spec.joints)]


def controller_block(spec: FixedSpec):
    """The controller's MyHDL block function for the spec's joints and the law's inputs:
    ``controller(clk, reset, start, ready, valid, <inputs per joint>, <tau per joint>,
    gain_we, gain_addr, gain_data, spec=..., ...)`` (:func:`port_order`)."""
    return _controller_for(spec.joints, tuple(port_names(spec) + output_names(spec)))


@functools.lru_cache(maxsize=16)
def _controller_for(joints: int, joint_ports: tuple[str, ...]):
    template = inspect.getsource(_controller)
    head = "def _controller(clk, reset, start, ready, valid, JOINT_PORTS, "
    if not template.startswith(head):
        raise AssertionError("the controller template's signature moved")
    ports = ", ".join(joint_ports)
    text = template.replace(head, f"def controller(clk, reset, start, ready, valid, {ports}, ",
                            1).replace('"""The N-joint controller;',
                                       f'"""The {joints}-joint controller;', 1)
    filename = f"<pumactl controller: {joints} joints>"
    linecache.cache[filename] = (len(text), None, text.splitlines(True), filename)
    # the function's globals are this module's own (not a copy), so that it finds what
    # the module holds when it is called, as the hand-written function did
    made: dict = {}
    exec(compile(text, filename, "exec"), globals(), made)
    return block(made["controller"])


# The template of controller_block, which writes the joint ports in place of JOINT_PORTS
# and the joint count in place of N (the docstring goes into the HDL as a comment).
def _controller(clk, reset, start, ready, valid, JOINT_PORTS, gain_we, gain_addr, gain_data,
                spec: FixedSpec, architecture: str = "parallel", pipeline: str = "multipliers",
                gains: str = "runtime", multipliers: int = 8, input_mode: str = "registered",
                report: dict | None = None, probes: dict | None = None):
    """The N-joint controller; ``report`` (a dict) receives the counts and the latency.

    ``multipliers`` is the budget of the serial architecture (ignored by the others).
    ``probes`` (a dict), when given, receives the internal control signals the proofs
    read (:mod:`hdl_gen.checks.proof`): ``busy``, ``clearing``, ``clear_addr``, ``gains`` (the
    copies the datapath reads) and, in the serial architecture, ``running``, ``cyc``
    and ``jid``."""
    here = locals()  # the joint ports, by name
    joints = spec.joints
    ports = {name: [here[f"{name}_{j}"] for j in range(joints)] for name in spec.law.inputs}
    insts = []
    load = Signal(bool(0))
    busy = Signal(bool(0))
    done = Signal(bool(0))
    # The consequent RAMs have no reset: after reset (and at power-up) a sweep
    # writes 0 into every word, one word per cycle, and ready stays 0 meanwhile.
    clear_depth = 0
    if architecture == "serial":
        clear_depth = serial.clear_depth(spec)
    elif spec.estimators:
        nq, nx = spec.partitions["q"].n, spec.partitions[spec.estimators[0]].n
        clear_depth = ((nq + 1) // 2) * ((nx + 1) // 2) * (1 if architecture == "parallel"
                                                            else joints)
    clearing = Signal(bool(clear_depth > 0))
    clear_addr = Signal(intbv(0, min=0, max=max(clear_depth, 2)))
    if probes is not None:
        probes.update(busy=busy, clearing=clearing, clear_addr=clear_addr,
                      clear_depth=clear_depth)
    if clear_depth:
        last_word = clear_depth - 1

        @always(clk.posedge)
        def sweep():
            if reset:
                clearing.next = 1
                clear_addr.next = 0
            elif clearing:
                if clear_addr == last_word:
                    clearing.next = 0
                    clear_addr.next = 0
                else:
                    clear_addr.next = clear_addr + 1

        insts.append(sweep)

    @always_comb
    def accept():
        load.next = start and not busy and not clearing
        ready.next = not busy and not clearing

    held = input_mode == "held"
    if held:  # the host holds the ports from start until valid: they are the registers
        registers = ports
        input_bits = 0
    else:
        registers = {name: [p.signed(spec.formats[spec.law.input_formats[name]].width)
                            for _ in range(joints)] for name in spec.law.inputs}
        for name in spec.law.inputs:
            for j in range(joints):
                insts.append(p.enable_register(clk, load, ports[name][j], registers[name][j]))
        input_bits = sum(len(r) for regs in registers.values() for r in regs)

    # gain registers (runtime) or constants, per gain and joint
    gain_src: dict[str, list] = {}
    gain_bits = 0
    stride = gain_stride(joints)
    for gi, name in enumerate(spec.law.gains):
        codes = [int(c) for c in spec.gains[name]]
        if gains == "constant":
            gain_src[name] = codes
            continue
        regs = [p.signed(spec.gain_formats[name].width) for _ in range(joints)]
        used = [p.signed(spec.gain_formats[name].width) for _ in range(joints)]
        for j in range(joints):
            insts.append(gain_register(clk, reset, gain_we, gain_addr, gain_data, load,
                                       regs[j], used[j], stride * gi + j, codes[j]))
        gain_bits += sum(len(r) + len(u) for r, u in zip(regs, used, strict=True))
        gain_src[name] = used
        if probes is not None:
            probes.setdefault("gains", []).extend(used)
            probes.setdefault("gains_written", []).extend(regs)

    proven = graph.proven_labels(spec, gains)  # narrowings that need no clamp
    exact = graph.exact_ranges(spec, gains)    # and the bits the others must test
    if architecture == "serial":
        sched = graph.schedule(graph.record(spec), multipliers)
        sb = serial.SerialBuilder(sched, clk, reset, load, registers, gain_src, clearing,
                                  clear_addr, proven, exact)
        sb.build()
        sb.outputs([here[name] for name in output_names(spec)])
        if probes is not None:
            probes.update(running=sb.running, cyc=sb.cyc, jid=sb.jid,
                          pass_cycles=sched.length, passes=joints)

        insts += [accept, handshake(clk, reset, load, sb.done, busy, valid), realize(sb.insts)]
        if report is not None:
            report.update(_serial_report(spec, gains, sched, sb, input_bits, gain_bits,
                                         joints * spec.formats["tau"].width))
        return insts

    valid0 = Signal(bool(0))
    datapaths: list[MyHDLOps] = []
    if architecture == "parallel":
        for j in range(joints):
            ops = MyHDLOps(spec, clk, reset, {n: registers[n][j] for n in spec.law.inputs},
                           valid0, 0, 1, {n: [gain_src[n][j]] for n in spec.law.gains},
                           pipeline, clearing, clear_addr, proven, stable=held, exact=exact)
            datapaths.append(ops)
    else:
        jid = Signal(intbv(0, min=0, max=p.joint_counter_max(joints)))
        last_joint = joints - 1

        @always(clk.posedge)
        def issue():
            if reset:
                valid0.next = 0
                jid.next = 0
            elif load:
                valid0.next = 1
                jid.next = 0
            elif valid0 and jid < last_joint:
                jid.next = jid + 1
            else:
                valid0.next = 0

        insts.append(issue)
        stage0 = {}
        for name in spec.law.inputs:
            stage0[name] = p.signed(len(registers[name][0]))
            for fn, args in p.pick(jid, registers[name], stage0[name]):
                insts.append(fn(*args))
        datapaths.append(MyHDLOps(spec, clk, reset, stage0, valid0, jid, joints, gain_src,
                                  pipeline, clearing, clear_addr, proven, exact=exact))

    for ops in datapaths:
        spec.law.run(ops)
        ops.finish()
    last = max(ops.outputs["tau"].stage for ops in datapaths)
    # Held inputs are valid on the accepting edge itself, so the first pipeline
    # registers take their sample on it: stage 0 is valid while `load` is. (Without a
    # register in the datapath, the output register takes that place: one cycle.)
    early = held and last >= 1
    if architecture == "parallel":  # valid0, the valid bit of stage 0
        insts.append(p.passthrough(load, valid0) if early
                     else p.reset_register(clk, reset, load, valid0))
    taus = [here[name] for name in output_names(spec)]
    if probes is not None:  # the valid pipeline (and, shared, the joint beside it)
        ops = datapaths[0]
        probes["stage_valid"] = [ops.valid_at(k) for k in range(last + 1)]
        if architecture == "shared":
            probes["stage_jid"] = [ops.jid_at(k) for k in range(last + 1)]
        probes["window"] = joints if architecture == "shared" else 1
        probes["stage_offset"] = 1 if early else 0
    if architecture == "parallel":
        outs = [ops.at(ops.outputs["tau"], last) for ops in datapaths]
        v_last = datapaths[0].valid_at(last)
        for j in range(joints):
            insts.append(p.state_register(clk, reset, v_last, outs[j], taus[j]))

        @always_comb
        def finished():
            done.next = v_last

        insts.append(finished)
    else:
        ops = datapaths[0]
        out = ops.at(ops.outputs["tau"], last)
        v_last, j_last = ops.valid_at(last), ops.jid_at(last)
        for j in range(joints):
            we = Signal(bool(0))
            insts.append(p.match_enable(v_last, j_last, we, j))
            insts.append(p.state_register(clk, reset, we, out, taus[j]))

        @always_comb
        def finished():
            done.next = v_last and j_last == last_joint

        insts.append(finished)

    insts += [accept, handshake(clk, reset, load, done, busy, valid)]
    for ops in datapaths:
        insts.append(realize(ops.instances))
    if report is not None:
        report.update(_report(spec, architecture, pipeline, gains, datapaths, last,
                              input_bits, gain_bits, sum(len(t) for t in taus), early))
        report["inputs"] = input_mode
    return insts


def _report(spec, architecture, pipeline, gains, datapaths, last, input_bits, gain_bits,
            output_bits, early: bool = False) -> dict:
    blocks: dict[str, dict[str, int]] = {}
    multiplies = []
    for ops in datapaths:
        for blk, counts in ops.counts.items():
            target = blocks.setdefault(blk, {})
            for kind, n in counts.items():
                target[kind] = target.get(kind, 0) + n
        multiplies += ops.multiplies
    extra = 2 if architecture == "shared" else 0
    latency = last + (0 if early else 1) + extra
    return {
        "architecture": architecture, "pipeline": pipeline, "gains": gains,
        "blocks": blocks, "multiplies": multiplies,
        "stages": last, "latency_cycles": latency,
        "initiation_interval_cycles": initiation_interval(latency),
        "joint_interval_cycles": 1 if architecture == "shared" else 0,
        "register_bits": {"inputs": input_bits, "gains": gain_bits, "outputs": output_bits,
                          "datapath": sum(o.register_bits for o in datapaths)},
        "max_intermediate_bits": max(o.max_intermediate_bits for o in datapaths),
    }


def _serial_report(spec, gains, sched, sb, input_bits, gain_bits, output_bits) -> dict:
    g = sched.graph
    blocks: dict[str, dict[str, int]] = {}
    for blk, counts in g.counts.items():
        blocks[blk] = {kind: spec.joints * n for kind, n in counts.items()}  # per sample
    hardware = dict(sb.counts)
    latency = serial.latency_cycles(sched)
    return {
        "architecture": "serial", "pipeline": "serial", "gains": gains,
        "blocks": blocks, "multiplies": [m for m in g.multiplies for _ in range(spec.joints)],
        "hardware_multipliers": sched.multipliers, "hardware": hardware,
        "schedule": {"pass_cycles": sched.length, "passes": spec.joints,
                     "multiplies_per_pass": sum(sched.multiplies_per_cycle()),
                     "multiplier_utilisation": sum(sched.multiplies_per_cycle())
                     / (sched.length * sched.multipliers)},
        "stages": sched.length, "latency_cycles": latency,
        "initiation_interval_cycles": initiation_interval(latency),
        "joint_interval_cycles": sched.length,
        "register_bits": {"inputs": input_bits, "gains": gain_bits, "outputs": output_bits,
                          "datapath": sb.register_bits},
        "max_intermediate_bits": g.max_intermediate_bits,
    }


# The controller's ports as signals: what the board top wires and the simulations drive.
def ports(spec: FixedSpec) -> dict:
    """Fresh signals for every port of the controller (:func:`controller_block`)."""
    sig = {"clk": Signal(bool(0)), "reset": ResetSignal(0, active=1, isasync=False),
           "start": Signal(bool(0)), "ready": Signal(bool(0)), "valid": Signal(bool(0))}
    for name in spec.law.inputs:
        for j in range(spec.joints):
            sig[f"{name}_{j}"] = p.signed(spec.formats[spec.law.input_formats[name]].width)
    for name in output_names(spec):
        sig[name] = p.signed(spec.formats["tau"].width)
    gw = spec.hdl.gain_word_length
    sig["gain_we"] = Signal(bool(0))
    sig["gain_addr"] = Signal(intbv(0, min=0, max=gain_address_bound(spec)))
    sig["gain_data"] = p.signed(gw)
    return sig


def port_order(spec: FixedSpec) -> list[str]:
    return (["clk", "reset", "start", "ready", "valid"] + port_names(spec)
            + output_names(spec) + ["gain_we", "gain_addr", "gain_data"])


def instantiate(spec: FixedSpec, sig: dict, **options):
    return controller_block(spec)(*[sig[k] for k in port_order(spec)], spec=spec, **options)
