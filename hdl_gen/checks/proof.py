"""Proofs of the controller's handshake and sequencing on the emitted Verilog.

The simulations check the latency and the initiation interval on the vectors they run;
these proofs hold for *every* input, every gain write and every start pattern, from
reset on. A checker is appended inside the exported module (it reads the internal
control registers by the names MyHDL gave them, recorded in the manifest as
``probes``), and Yosys' own temporal induction proves its assertions::

    sat -tempinduct -prove-asserts -set-assumes -set-init-zero -verify

which needs no external solver. The datapath is cut away first (the torque outputs are
not ports of the proof), so what is proven is the control logic alone, which is what the
properties are about. The four properties, with ``L`` the latency and ``II = L + 1``
the initiation interval of the manifest:

latency
    ``valid`` rises exactly ``L`` rising edges after the edge that accepted a
    ``start``, and at no other time.
interval
    ``ready`` is low while a sample is in flight and high again ``L`` edges after the
    accepting edge, so with ``start`` held high the next sample is accepted ``II`` edges
    after the last one; after reset it rises when the RAM clearing sweep ends.
gains
    the gain copies the datapath reads do not change while a sample is in flight: a
    write lands before or after a sample, never during it; and the datapath reads only
    the copies: in the netlist (Yosys, before any cut), each written gain register
    drives nothing but its own hold and its copy (:func:`gain_fanout`). Both together
    mean an in-flight sample's outputs cannot depend on a write after its ``start``:
    a datapath that multiplies by the written register instead of its copy fails the
    second half, a copy that follows the writes fails the first.
sequencer
    the sequencer (pass cycle ``cyc`` and joint ``jid`` of the serial architecture; the
    ``valid`` pipeline of the others) and the clearing sweep stay in their legal states,
    and the sequencer's position is the edges since the accepting edge.
liveness
    the core cannot stay unready: ``D`` edges after reset is released (``D`` the RAM
    clearing sweep's depth, 0 without RAMs), ``ready`` is high whenever no sample is in
    flight. Stated as a safety property with a saturating counter of the edges since
    reset, so that induction proves it; the sweep's address is that counter while it
    runs. With ``latency`` (an accepted sample's ``valid`` comes at exactly ``L``) and
    ``interval`` (``ready`` is back at ``valid``), a core that never accepts, never
    ends its clearing sweep or drops a ``start`` cannot be proven.

The properties are proven together, as one inductive invariant: each is the others'
strengthening. A failed proof names the time step of Yosys' counterexample. A design
with constant gains has no ``gains`` property: there is no write to hold off.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.toolchain import tools

PROPERTIES = {
    "latency": "valid rises exactly L edges after the accepting edge, and only then",
    "interval": "ready is low while a sample is in flight and high L edges after the "
                "accepting edge (II = L + 1 with start held high)",
    "gains": "the gain copies the datapath reads hold still while a sample is in flight",
    "sequencer": "the sequencer and the clearing sweep stay in their legal states",
    "liveness": "ready is high D edges after reset (D: the clearing sweep) whenever no "
                "sample is in flight",
}
CHECKED_FILE = "proof_checked.v"  # the emitted module with the checker appended
LOG_FILE = "proof.log"


@dataclass(frozen=True)
class ProofResult:
    """What :func:`prove` found."""

    ran: bool
    proven: bool = False
    properties: tuple[str, ...] = tuple(PROPERTIES)
    induction_length: int | None = None  # the k of the k-induction that closed it
    failed_step: int | None = None       # the counterexample's time step, when it failed
    reason: str = ""
    # each property's assertions as the checker states them ("whenever c: claim")
    assertions: dict | None = None

    def as_dict(self) -> dict:
        return {"ran": self.ran, "proven": self.proven, "properties": list(self.properties),
                "induction_length": self.induction_length, "failed_step": self.failed_step,
                "reason": self.reason, "assertions": self.assertions or {}}


def _bits(n: int) -> int:
    return max(int(n).bit_length(), 1)


def clauses(probes: dict, latency: int) -> dict[str, list[tuple[str, str]]]:
    """The checker's assertions, per property: ``(condition, claim)`` pairs in Verilog,
    each read as "whenever condition, claim" (from the cycle after the first reset on)."""
    L = int(latency)
    busy, clearing, clear_addr = probes["busy"][0], probes["clearing"][0], \
        probes["clear_addr"][0]
    out: dict[str, list[tuple[str, str]]] = {name: [] for name in PROPERTIES}
    out["latency"] += [("1", "valid == prf_valid_now")]
    out["interval"] += [("prf_flight", "!ready"), ("prf_valid_now", "ready"),
                        (f"!prf_live && !{busy} && !{clearing}", "ready")]
    out["gains"] += [("prf_live && prf_age >= 1", f"{name} == prf_gain_was_{i}")
                     for i, (name, _width) in enumerate(probes.get("gains", []))]
    if not out["gains"]:  # constant gains: no gain port, nothing to hold; not claimed
        del out["gains"]
    seq = out["sequencer"]
    seq += [("1", f"{busy} == prf_flight"), ("1", f"prf_age <= {L}"),
            ("!prf_live", "prf_age == 0"), (clearing, "!prf_live && !valid")]
    depth = int(probes.get("clear_depth", 0))
    if depth:
        seq += [("1", f"{clear_addr} < {depth}"), (f"!{clearing}", f"{clear_addr} == 0")]
    if "running" in probes:
        running, cyc, jid = probes["running"][0], probes["cyc"][0], probes["jid"][0]
        passes, P = int(probes["passes"]), int(probes["pass_cycles"])
        # jid * P as a choice of constants: a multiplier would swamp the SAT problem
        pass_start = "(" + "".join(f"{jid} == {j} ? {j * P} : " for j in range(passes - 1)) \
            + f"{(passes - 1) * P})"
        seq += [("1", f"{cyc} < {P}"), ("1", f"{jid} < {passes}"),
                ("1", f"{running} == prf_flight"),
                (running, f"prf_age == {pass_start} + {cyc}"),
                (f"!{running}", f"{cyc} == 0 && {jid} == 0")]
    # liveness: D edges after reset, ready whenever idle; the sweep counts those edges
    live = out.setdefault("liveness", [])
    live.append((f"prf_since >= {depth} && !prf_flight", "ready"))
    if depth:
        live += [(clearing, f"{clear_addr} == prf_since"), (clearing, f"prf_since < {depth}")]
    window = int(probes.get("window", 1))
    # held inputs: stage 0 is valid in the accepting cycle itself, stage k k - 1 edges on
    offset = int(probes.get("stage_offset", 0))
    jids = probes.get("stage_jid", [])
    for k, (name, _width) in enumerate(probes.get("stage_valid", [])):
        if k < offset:
            seq.append(("!reset", f"{name} == prf_accept"))
            continue
        # the valid pipeline: stage k holds a joint from k to k + window - 1 edges on
        a = k - offset
        seq.append(("1", f"{name} == (prf_live && prf_age >= {a} && prf_age <= "
                         f"{a + window - 1})"))
        if jids:
            seq.append((name, f"{jids[k][0]} == prf_age - {k}"))
    return out


def checker(probes: dict, latency: int) -> str:
    """Verilog of the checker appended inside the exported module (before ``endmodule``).

    ``probes`` is the manifest's record: internal signal names and widths, and the
    ``clear_depth`` and (serial) ``pass_cycles`` figures. Besides the assertions, a wire
    ``prf_ok_<property>`` per property is 0 in a step that breaks it, so a
    counterexample's trace shows which property fails, and when.
    """
    L = int(latency)
    w = _bits(L + 1)
    depth = int(probes.get("clear_depth", 0))
    gains = probes.get("gains", [])
    lines = [
        "",
        "// ---- proof checker (hdl_gen.checks.proof), not part of the design ----",
        "reg prf_started = 0;   // the first cycle is a reset (assumed below)",
        "reg prf_live = 0;      // a sample is in flight, or its valid cycle is now",
        f"reg [{w - 1}:0] prf_age = 0;  // edges since the accepting edge",
        "wire prf_accept = start && ready && !reset;",
        f"reg [{_bits(depth + 1) - 1}:0] prf_since = 0;  // edges since reset, to {depth}",
    ]
    lines += [f"reg signed [{width - 1}:0] prf_gain_was_{i} = 0;"
              for i, (_name, width) in enumerate(gains)]
    lines += ["always @(posedge clk) begin", "  prf_started <= 1;"]
    lines += [f"  prf_gain_was_{i} <= {name};" for i, (name, _width) in enumerate(gains)]
    lines += [
        "  if (reset) prf_since <= 0;",
        f"  else if (prf_since < {depth}) prf_since <= prf_since + 1;",
        "  if (reset) begin prf_live <= 0; prf_age <= 0; end",
        "  else if (prf_accept) begin prf_live <= 1; prf_age <= 0; end",
        f"  else if (prf_live && prf_age < {L}) prf_age <= prf_age + 1;",
        "  else begin prf_live <= 0; prf_age <= 0; end",
        "end",
        f"wire prf_flight = prf_live && prf_age < {L};  // the datapath is working",
        f"wire prf_valid_now = prf_live && prf_age == {L};",
    ]
    per = clauses(probes, latency)
    for name, items in per.items():
        terms = " && ".join(f"(!({c}) || ({x}))" for c, x in items) or "1"
        lines.append(f"(* keep *) wire prf_ok_{name} = !prf_started || ({terms});")
    lines += ["always @* begin", "  if (!prf_started) assume(reset);", "  if (prf_started) begin"]
    for name, items in per.items():
        lines.append(f"    // {name}: {PROPERTIES[name]}")
        lines += [f"    if ({c}) assert({x});" if c != "1" else f"    assert({x});"
                  for c, x in items]
    lines += ["  end", "end", ""]
    return "\n".join(lines)


def checked_source(verilog: str, probes: dict, latency: int) -> str:
    """The exported module's text with :func:`checker` inserted before its ``endmodule``."""
    end = verilog.rindex("endmodule")
    return verilog[:end] + checker(probes, latency) + verilog[end:]


def script(source: str, top: str, outputs: list[str], max_steps: int,
           bmc_depth: int | None = None) -> str:
    """The Yosys script: read the checked module, cut the datapath, prove by induction
    (or, with ``bmc_depth``, look for a counterexample in that many steps from reset)."""
    cut = " ".join(f"w:{name}" for name in outputs)
    return "\n".join([
        f"read_verilog -formal {source}",
        f"hierarchy -top {top}",
        "proc",
        "chformal -lower",
        # the torques are not ports of the proof: the datapath behind them goes away
        f"delete -output {cut}",
        "opt_clean -purge",
        "memory",
        "opt -fast",
        "dffunmap",
        (f"sat -tempinduct -prove-asserts -set-assumes -set-init-zero -maxsteps {max_steps} "
         "-verify") if bmc_depth is None else
        f"sat -seq {bmc_depth} -prove-asserts -set-assumes -set-init-zero -show-public -verify",
        "",
    ])


FANOUT_FILE = "gain_fanout.json"  # the netlist the gain fan-out is read from


def _is_register(cell_type: str) -> bool:
    """A Yosys internal flip-flop ($dff, $sdffe, ...) or latch, after ``proc``."""
    return (cell_type.startswith("$") and "dff" in cell_type) or cell_type == "$dlatch"


def gain_fanout(netlist: dict, top: str, written: list[str], copies: list[str]) -> list[str]:
    """What each written gain register drives beyond its own hold and its copy, from a Yosys
    JSON netlist (after ``proc; flatten; opt_clean``): one line per offender, ``[]`` when
    the datapath reads only the copies.

    The forward cone of a written register's bits is followed through combinational
    cells to the registers and output ports it reaches; any register other than itself
    and its copy, or any output port, is a path from a write to the datapath.
    """
    module = netlist["modules"][top]
    names = {}
    for name, net in module["netnames"].items():
        for bit in net["bits"]:
            if isinstance(bit, int):
                names.setdefault(bit, name)
    readers: dict[int, list[str]] = {}
    for cname, cell in module["cells"].items():
        for port, direction in cell.get("port_directions", {}).items():
            if direction == "input":
                for bit in cell["connections"][port]:
                    if isinstance(bit, int):
                        readers.setdefault(bit, []).append(cname)
    outputs = {bit for p in module["ports"].values() if p["direction"] == "output"
               for bit in p["bits"] if isinstance(bit, int)}
    regs_of = {}  # a register cell -> the net name of its Q
    for cname, cell in module["cells"].items():
        if _is_register(cell["type"]):
            q = [b for b in cell["connections"].get("Q", []) if isinstance(b, int)]
            regs_of[cname] = names.get(q[0], cname) if q else cname
    problems = []
    for src, copy in zip(written, copies, strict=True):
        start = module["netnames"].get(src, {}).get("bits", [])
        seen, frontier = set(), [b for b in start if isinstance(b, int)]
        reached_regs, reached_out = set(), False
        while frontier:
            bit = frontier.pop()
            if bit in seen:
                continue
            seen.add(bit)
            reached_out |= bit in outputs
            for cname in readers.get(bit, []):
                cell = module["cells"][cname]
                if _is_register(cell["type"]):
                    reached_regs.add(regs_of[cname])
                    continue
                for port, direction in cell["port_directions"].items():
                    if direction == "output":
                        frontier += [b for b in cell["connections"][port] if isinstance(b, int)]
        extra = sorted(reached_regs - {src, copy})
        if extra or reached_out:
            what = ", ".join(extra[:4]) + (" ..." if len(extra) > 4 else "")
            problems.append(f"{src} drives {what or ''}{' and an output' if reached_out else ''}"
                            f" besides its copy {copy}")
    return problems


def _check_fanout(cmd: list[str], folder: Path, top: str, probes: dict,
                  timeout: float | None) -> list[str] | str:
    """The written gain registers' offenders (a list), or why the check could not run."""
    import json

    script = (f"read_verilog {top}.v; hierarchy -top {top}; proc; flatten; opt_clean; "
              f"write_json {FANOUT_FILE}")
    (folder / FANOUT_FILE).unlink(missing_ok=True)
    proc = tools.run("yosys", [*cmd, "-q", "-p", script], folder, timeout=timeout)
    path = folder / FANOUT_FILE
    if proc.returncode != 0 or not path.exists():
        return tools.failure("yosys (the gain fan-out netlist)", proc)
    netlist = json.loads(path.read_text())
    path.unlink()
    return gain_fanout(netlist, top, [n for n, _ in probes["gains_written"]],
                       [n for n, _ in probes["gains"]])


def prove(folder: Path, top: str, probes: dict, latency: int, outputs: list[str], *,
          max_steps: int = 4, bmc_depth: int | None = None,
          timeout: float | None = None) -> ProofResult:
    """Prove the four :data:`PROPERTIES` on ``folder/<top>.v``; write the checked source,
    the script and Yosys' log beside it.

    ``max_steps`` bounds the induction length: the invariant is inductive in one step, so
    a proof that needs more has found a gap in it, not a deeper truth. ``bmc_depth``
    instead searches ``bmc_depth`` steps from reset for a counterexample (a bounded check,
    not a proof: what a failed proof's design does wrong, and when).
    """
    found = tools.find("yosys")
    if not found.found:
        return ProofResult(ran=False, reason=f"Yosys not found: {found.reason}")
    cmd = found.command
    folder = Path(folder)
    verilog = (folder / f"{top}.v").read_text()
    (folder / CHECKED_FILE).write_text(checked_source(verilog, probes, latency))
    (folder / "proof.ys").write_text(script(CHECKED_FILE, top, outputs, max_steps, bmc_depth))
    log_path = folder / LOG_FILE
    log_path.unlink(missing_ok=True)  # an earlier run's log is never read as this one's
    proc = tools.run("yosys", [*cmd, "-q", "-l", LOG_FILE, "-s", "proof.ys"], folder,
                     timeout=timeout)
    log = log_path.read_text(errors="replace") if log_path.exists() else ""
    result = read_log(log, proc.returncode)
    stated = {name: [f"{x}" if c == "1" else f"whenever {c}: {x}" for c, x in items]
              for name, items in clauses(probes, latency).items()}
    if "gains" in stated and probes.get("gains_written"):
        stated["gains"].append("the written gain registers drive only their copies "
                               "(netlist fan-out)")
        offenders = _check_fanout(cmd, folder, top, probes, timeout)
        if isinstance(offenders, str):
            return ProofResult(ran=False, reason=offenders, assertions=stated)
        if offenders and result.ran:
            return ProofResult(ran=True, proven=False, properties=("gains",),
                               reason="the datapath reads a written gain register, not its "
                                      f"copy: {offenders[0]}", assertions=stated)

    names = result.properties if not result.proven else tuple(stated)
    return dataclasses.replace(result, properties=tuple(n for n in names if n in stated),
                               assertions=stated)


def read_log(log: str, returncode: int) -> ProofResult:
    """The result of a proof from Yosys' log and exit status (both must agree)."""
    if "Induction step proven: SUCCESS!" in log and returncode == 0:
        lengths = [int(x) for x in re.findall(r"Trying induction with length (\d+)", log)]
        return ProofResult(ran=True, proven=True,
                           induction_length=lengths[-1] if lengths else None)
    if "SAT proof finished - no model found: SUCCESS!" in log and returncode == 0:
        return ProofResult(ran=True, proven=False, reason="no counterexample within the bound")
    if "proof failed" in log and "model found for base case" not in log:
        return ProofResult(ran=True, proven=False,
                           reason="not inductive within the step bound")
    if "model found" in log and "FAIL!" in log:
        broken = [(int(t), name) for t, name in
                  re.findall(r"^\s+(\d+) \\prf_ok_(\w+)\s+0\s", log, re.M)]
        step, names = None, ()
        if broken:
            step = min(t for t, _ in broken)
            names = tuple(n for t, n in broken if t == step)
        return ProofResult(ran=True, proven=False, failed_step=step,
                           properties=names or tuple(PROPERTIES),
                           reason="a counterexample exists")
    lines = [ln for ln in log.splitlines() if ln.startswith("ERROR")]
    return ProofResult(ran=False, reason=lines[-1] if lines else f"yosys exit {returncode}")
