"""``report.json`` and ``report.md`` of an export folder, rendered from its records.

The analytic section comes from the export's ``manifest.json`` (the elaboration of the
design); every other section is the result of a stage's record
(:mod:`hdl_gen.flow.stages`): the synthesis, the proofs, the route, the routed netlist's
simulation, the Spartan-3E estimate, the SMC-only row and the bitstream. This module
runs no tool: a section whose stage has not run says so, and names the command that
runs it. A record whose inputs changed since it was written is listed as stale.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from hdl_gen.catalog import devices
from hdl_gen.checks import proof
from hdl_gen.toolchain import route, synth, timing
from pumactl.io import files
from pumactl.spec import PumactlError


def mult18_equivalents(a_bits: int, b_bits: int) -> int:
    """MULT18X18 blocks a signed a x b multiply needs: 17-bit magnitude slices per operand."""
    def pieces(bits: int) -> int:
        return 1 if bits <= 18 else math.ceil((bits - 1) / 17)

    return pieces(a_bits) * pieces(b_bits)


def analytic(manifest: dict) -> dict:
    mults = manifest["multiplies"]
    hardware = manifest.get("hardware_multipliers")
    if hardware:  # serial: the products share this many multipliers
        widest = max((mult18_equivalents(m["a_bits"], m["b_bits"]) for m in mults), default=1)
        equivalents = hardware * widest
    else:
        equivalents = sum(mult18_equivalents(m["a_bits"], m["b_bits"]) for m in mults)
    return {"operators": manifest["operators"],
            "multiplies": len(mults),
            "multiplies_by_constant": sum(m["constant"] for m in mults),
            "hardware_multipliers": hardware,
            "schedule": manifest.get("schedule"),
            "mult18x18_equivalents": equivalents,
            "register_bits": manifest["register_bits"],
            "latency_cycles": manifest["latency_cycles"],
            "initiation_interval_cycles": manifest["initiation_interval_cycles"],
            "architecture": manifest["architecture"], "pipeline": manifest["pipeline"],
            "gains": manifest["gains"]}


MANIFEST_KEYS = ("config_hash", "multiplies", "operators", "register_bits")


def read_manifest(folder: Path) -> dict:
    """An export's ``manifest.json``, or PumactlError saying why it cannot be read."""
    path = Path(folder) / "manifest.json"
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise PumactlError(f"{path}: not a readable export manifest ({err})") from None
    missing = [k for k in MANIFEST_KEYS if not isinstance(manifest, dict) or k not in manifest]
    if missing:
        raise PumactlError(f"{path}: not an export manifest (missing {', '.join(missing)})")
    return manifest


SECTIONS = (("synthesis", "synthesise"), ("proofs", "prove"), ("route", "route"),
            ("gatelevel", "gatelevel"), ("timing", "estimate"))
OPTIONAL = (("smc_only", "smc-only"), ("bitstream", "bitstream"))  # present when they apply


def render(folder: Path) -> dict:
    """Write ``report.json`` and ``report.md`` from the folder's manifest and stage
    records; return the report. Runs no tool.

    Raises
    ------
    PumactlError
        The manifest or a record cannot be read.
    """
    from hdl_gen.flow.stages import record

    folder = Path(folder)
    manifest = read_manifest(folder)
    report = {"config_hash": manifest["config_hash"], "analytic": analytic(manifest)}
    try:
        records = {stage: record.read(folder, stage) for stage in record.STAGE_ORDER}
    except ValueError as err:
        raise PumactlError(str(err)) from None
    for key, stage in (*SECTIONS, *OPTIONAL):
        rec = records[stage]
        if rec is not None and rec.result is not None:
            report[key] = rec.result
        elif (key, stage) in SECTIONS:
            report[key] = {"ran": False, "reason": f"the {stage} stage has not run "
                           f"(pumactl hdl-stage {stage} {folder})"}
    # a record that ran on files changed since (its design converted again, say)
    stale = {stage: changed for stage, rec in records.items() if rec is not None and rec.ran
             and (changed := rec.stale_inputs(folder))}
    report["device"] = device_section(manifest, report)
    if stale:
        report["stale"] = stale
    files.write_text(folder / "report.json", json.dumps(report, indent=2) + "\n")
    files.write_text(folder / "report.md", markdown(report))
    return report


def stale_lines(report: dict) -> list[str]:
    """One line per stale record: the stage, the inputs that changed since, the fix."""
    return [f"stale: the {stage} record predates {', '.join(changed)}; run pumactl "
            f"hdl-stage {stage} again" for stage, changed in report.get("stale", {}).items()]


def proof_line(p: dict) -> str:
    """One line: what was proven, or why not; a design without a gain port says so, and
    never claims a proof "for every gain write"."""
    if not p.get("ran"):
        return f"proofs not run: {p.get('reason', 'not in this report')}"
    names = ", ".join(p["properties"])
    if p["proven"]:
        over = "every input and gain write" if "gains" in p["properties"] else \
            "every input (no gain port: the gains are constants of this design)"
        return (f"proven for {over} ({names}): latency "
                f"{p['latency_cycles']} cycles, interval {p['initiation_interval_cycles']} "
                f"cycles (Yosys sat -tempinduct, induction length {p['induction_length']})")
    where = f" at time step {p['failed_step']}" if p.get("failed_step") else ""
    return f"PROOF FAILED ({names}): {p['reason']}{where}; see {proof.LOG_FILE}"


def gatelevel_markdown(g: dict | None) -> list[str]:
    """The routed netlist's simulation, one paragraph."""
    if not g:
        return []
    if not g.get("ran"):
        return ["## Routed netlist, simulated", "", f"Not run: {g.get('reason')}.", ""]
    verdict = "bit-exact with the integer model" if g["passed"] else \
        f"**{g['mismatches']} mismatches, {g['timing_errors']} timing errors**"
    return ["## Routed netlist, simulated", "",
            f"`{g['netlist']}` (the netlist placed and routed, from the route's synthesis) in "
            f"Icarus Verilog with Yosys' ECP5 cell models: {g['vectors']} of the "
            f"{g['of_vectors']} vectors, {verdict}; latency {g['latency'][0]} cycles, interval "
            f"{g['initiation_interval'][0]}.", ""]


def proof_markdown(p: dict) -> list[str]:
    """Each property the proof covered: its meaning, and the checker's assertions as
    written (what exactly was proven, at which induction length)."""
    lines = [f"{proof_line(p)}.", ""]
    stated = p.get("assertions") or {}
    for name in (p.get("properties") or []) if p.get("ran") else []:
        lines.append(f"- **{name}**: {proof.PROPERTIES[name]}"
                     + (f" (proven, induction length {p['induction_length']})"
                        if p.get("proven") else ""))
        lines += [f"  - `{a}`" for a in stated.get(name, [])]
    if p.get("ran") and "gains" not in (p.get("properties") or []) and "gains" not in stated:
        lines.append("- **gains**: not claimed: this design has no gain port (hdl.gains: "
                     "constant)")
    return [*lines, ""]


def device_section(manifest: dict, report: dict) -> dict:
    """The design against the target device's budgets and the control period."""
    dev = devices.get(manifest.get("device", "xa3s1600e"))
    s, t, a = report["synthesis"], report["timing"], report["analytic"]
    if s["ran"]:
        resources, basis = dev.fits(s["summary"]), "Yosys"
    else:  # the multipliers are known from the elaboration alone
        used = a["mult18x18_equivalents"]
        resources = {"MULT18X18": {"used": used, "capacity": dev.mult18x18,
                                   "fraction": used / dev.mult18x18,
                                   "fits": used <= dev.mult18x18}}
        basis = "the elaboration (no synthesis: LUTs and flip-flops unknown)"
    fits = all(r["fits"] for r in resources.values())
    out = {"device": dev.describe(), "basis": basis, "resources": resources,
           "fits": fits if (fits is False or s["ran"]) else None}
    rate = manifest.get("control_rate_hz")
    if rate and t.get("ran"):
        period_us = 1e6 / rate
        latency_us = t["computation_time_us"]
        out.update(control_period_us=period_us, latency_us=latency_us,
                   margin_us=period_us - latency_us,
                   latency_fraction_of_period=latency_us / period_us,
                   meets_period=latency_us <= period_us)
    return out


def fit_line(report: dict) -> str:
    """One line: does the design fit the device, and by how much (the report's first line)."""
    d = report.get("device")
    if not d:
        return "device fit not checked (an old report)"
    name = d["device"]["name"]
    res = ", ".join(f"{k} {v['used']} of {v['capacity']} ({100 * v['fraction']:.1f} %)"
                    for k, v in d["resources"].items())
    timing_part = ""
    if "latency_us" in d:
        timing_part = (f"; latency {d['latency_us']:.3f} us of the "
                       f"{d['control_period_us']:.0f} us control period "
                       f"({100 * d['latency_fraction_of_period']:.2f} %)")
    if d["fits"] is None:
        return f"fits the {name}: unknown, {d['basis']}: {res}{timing_part}"
    if d["fits"]:
        return f"fits the {name}: yes ({res}){timing_part}"
    over = ", ".join(f"{k} {v['used']} of {v['capacity']}" for k, v in d["resources"].items()
                     if not v["fits"])
    return f"DOES NOT FIT the {name}: {over} (all: {res}){timing_part}"


def comparison_rows(report: dict) -> list[list[str]]:
    """The paper's five figures, this design, and (for the full controller) its
    SMC-only datapath: one row each."""
    p = synth.PAPER
    rows = [["paper (XA3S1600E)", str(p["LUTs"]), str(p["MULT18X18"]), str(p["registers"]),
             f"{p['fmax_mhz']} MHz", f"{p['computation_time_us']} us"]]

    def row(name, su, fmax, ct, cycles):
        return [name, str(su["LUTs"]), str(su["MULT18X18"]), str(su["flip-flops"]),
                f"{fmax:.1f} MHz (est.)", f"{ct:.3f} us ({cycles} cycles)"]

    s, t, a = report["synthesis"], report["timing"], report["analytic"]
    label = "this design" + (" (with the fuzzy estimators)" if "smc_only" in report else "")
    if s["ran"] and t["ran"]:
        rows.append(row(label, s["summary"], t["spartan3e_estimate"]["fmax_mhz"],
                        t["computation_time_us"], a["latency_cycles"]))
    o = report.get("smc_only")
    if o and o["ran"]:
        rows.append(row("its SMC-only datapath (like for like)", o["summary"], o["fmax_mhz"],
                        o["computation_time_us"], o["latency_cycles"]))
    return rows


def paper_rows(report: dict) -> list[tuple[str, str, str, bool]]:
    """(figure, ours, paper, meets) for the paper's five FPGA figures."""
    s, t, a = report["synthesis"], report["timing"], report["analytic"]
    if not s["ran"]:
        return []
    su, p, cap = s["summary"], synth.PAPER, synth.XA3S1600E
    f, ct = ((t["spartan3e_estimate"]["fmax_mhz"], t["computation_time_us"]) if t["ran"]
             else (0.0, math.inf))
    meets = synth.meets_paper(su["LUTs"], su["MULT18X18"], su["flip-flops"], f, ct)
    counts = (("LUTs", "LUTs", su["LUTs"], cap["LUTs"]),
              ("MULT18X18", "MULT18X18", su["MULT18X18"], cap["MULT18X18"]),
              ("registers (flip-flops)", "registers", su["flip-flops"], cap["flip-flops"]))
    rows = [(label, f"{ours} of {capacity} ({100 * ours / capacity:.1f} %)", str(p[figure]),
             "meets" if meets[figure] else "misses")
            for label, figure, ours, capacity in counts]
    if t["ran"]:
        est = t["spartan3e_estimate"]
        sens = est.get("sensitivity")
        if sens:  # the unsourced delays at +-25 % and the routing band decide the verdict
            slow, fast = sens["slowest_mhz"], sens["fastest_mhz"]
            fmax_verdict = timing.verdict(slow, fast, p["fmax_mhz"])
            # the computation time is the latency over the clock: at most the paper's 0.1 us
            # means a clock of at least latency / 0.1 us, judged on the same range
            time_verdict = timing.verdict(slow, fast,
                                          a["latency_cycles"] / p["computation_time_us"])
            spread = f" ({slow:.1f} to {fast:.1f} with the unsourced delays at +-25 %)"
        else:
            fmax_verdict = "meets" if meets["Fmax"] else "misses"
            time_verdict = "meets" if meets["computation time"] else "misses"
            spread = ""
        rows += [("max clock (estimate)", f"{f:.1f} MHz{spread}", f"{p['fmax_mhz']} MHz",
                  fmax_verdict),
                 ("computation time", f"{ct:.3f} us ({a['latency_cycles']} cycles)",
                  f"{p['computation_time_us']} us", time_verdict)]
    return rows


def routed_paper_rows(report: dict) -> list[tuple[str, str, bool]]:
    """(figure, ours, meets) for the paper's five figures, post-route on the real device:
    the largest resource use and the slowest seed's Fmax over the seeds."""
    r = report.get("route", {})
    if not r.get("ran"):
        return []
    res = r["resources"]

    def used(key: str) -> int:
        hit = next((v for k, v in res.items() if k.startswith(key)), None)
        return int(hit["used"]["max"]) if hit else 0

    luts, mult, regs = used("LUTs"), used("multipliers"), used("registers")
    fmax, time = r["fmax_mhz"]["min"], r["latency_us"]["at_the_slowest_seed"]
    meets = synth.meets_paper(luts, mult, regs, fmax, time)
    return [("LUTs", f"{luts} LUT4", meets["LUTs"]),
            ("MULT18X18", f"{mult} MULT18X18D", meets["MULT18X18"]),
            ("registers (flip-flops)", str(regs), meets["registers"]),
            ("max clock", f"{fmax:.1f} MHz", meets["Fmax"]),
            ("computation time", f"{time:.3f} us", meets["computation time"])]


def markdown(report: dict) -> str:
    a = report["analytic"]
    r = report.get("route", {"ran": False, "reason": "not in this report"})
    lines = [f"# Resource report: {route.line(r)}", "", f"Spartan-3E: {fit_line(report)}", "",
             *(text for line in stale_lines(report) for text in (f"**{line}**", "")),
             *route_markdown(r), *bitstream_markdown(report.get("bitstream")),
             *gatelevel_markdown(report.get("gatelevel")),
             "## Control properties", "",
             *proof_markdown(report.get("proofs", {})),
             (f"Design: serial on {a['hardware_multipliers']} multiplier(s), gains "
              f"{a['gains']}; " if a.get("hardware_multipliers") else
              f"Design: {a['architecture']}, pipeline {a['pipeline']}, gains {a['gains']}; ")
             + f"config hash `{report['config_hash']}`.", "", "## Analytic (from the elaboration)",
             "", f"- multiplies: {a['multiplies']} ({a['multiplies_by_constant']} by a constant),"
             f" {a['mult18x18_equivalents']} MULT18X18 equivalents at their operand widths",
             *([f"- serial: {a['hardware_multipliers']} hardware multipliers; "
                f"{a['schedule']['pass_cycles']} cycles per joint pass, "
                f"{a['schedule']['passes']} passes; multiplier "
                f"utilisation {100 * a['schedule']['multiplier_utilisation']:.0f} %"]
               if a.get("hardware_multipliers") else []),
             f"- register bits: {a['register_bits']}",
             f"- latency: {a['latency_cycles']} cycles; initiation interval "
             f"{a['initiation_interval_cycles']} cycles", "", "## Synthesis (Yosys, xc3se)", ""]
    s = report["synthesis"]
    if s["ran"]:
        lines += ["| cell | count |", "|---|---|"]
        lines += [f"| {k} | {v} |" for k, v in s["summary"].items()]
        lines += ["", "## Against the paper (XA3S1600E)", "",
                  "| figure | ours | paper | meets |", "|---|---|---|---|"]
        lines += [f"| {r} | {o} | {p} | {m} |" for r, o, p, m in paper_rows(report)]
        routed = routed_paper_rows(report)
        if routed:
            lines += ["", f"Post-route on the {report['route']['part']} (the largest use and "
                      "the slowest seed over the seeds): "
                      + "; ".join(f"{f} {o} ({'meets' if m else 'misses'})"
                                  for f, o, m in routed) + "."]
        lines += ["", "| design | LUTs | MULT18X18 | registers | max clock | computation time |",
                  "|---|---|---|---|---|---|"]
        lines += ["| " + " | ".join(r) + " |" for r in comparison_rows(report)]
    else:
        lines.append(f"Not produced: {s['reason']}.")
    lines += ["", "## Timing", ""]
    t = report["timing"]
    if t["ran"]:
        e = t["spartan3e_estimate"]
        lines += [f"- **Spartan-3E -4, estimate**: {e['fmax_mhz']:.1f} MHz (critical path "
                  f"{e['path_ns']:.2f} ns: {e['logic_ns']:.2f} ns of cells incl. clock-to-out "
                  f"and setup, plus {100 * e['routing_share']:.0f} % routing). Cells on the "
                  f"path: {', '.join(f'{k} x{v}' for k, v in e['cells_on_path'].items())}.",
                  *(["  Band over the routing share: "
                     + ", ".join(f"{k}: {v:.1f} MHz" for k, v in e["fmax_band_mhz"].items())
                     + " (0.5 is the central value; the place and route section above "
                     "gives the measured routing share of a real device's critical paths)."]
                    if "fmax_band_mhz" in e else []),
                  f"- **Computation time**: {t['computation_time_us']:.3f} us "
                  f"({a['latency_cycles']} cycles at the estimated Fmax)."]
        if e.get("delay_sources"):
            sens = e.get("sensitivity", {})
            per = sens.get("per_value", {})
            lines += ["", "### Delay model (Spartan-3E, speed grade -4)", "",
                      "A value no stored copy of DS312 shows is marked **no** and bounded: the "
                      "estimate's Fmax with it at -25 % and +25 % (the others as they are)."
                      + (f" All of them at once: {sens['slowest_mhz']:.1f} to "
                         f"{sens['fastest_mhz']:.1f} MHz; a paper figure inside that range "
                         "reads \"depends on unsourced values\"." if sens else ""), "",
                      "| symbol | ns | what | source | confirmed | Fmax at -25 % / +25 % |",
                      "|---|---|---|---|---|---|"]
            lines += [f"| {r['symbol']} | {r['ns']} | {r['what']} | {r['source']} | "
                      f"{'yes' if r['confirmed'] else '**no**'} | "
                      + (f"{per[r['symbol']][0]:.1f} / {per[r['symbol']][1]:.1f} MHz |"
                         if r["symbol"] in per else "- |") for r in e["delay_sources"]]
    else:
        lines.append(f"Not produced: {t['reason']}.")
    return "\n".join(lines) + "\n"


def timing_text(b: dict) -> str:
    """A bitstream's timing as it may be claimed: met and the Fmax (min / median / max
    over the placer seeds, and the seed packed), or why neither is."""
    seeds = b.get("seeds") or [{"seed": b["seed"], "fmax_mhz": b["fmax_mhz"],
                                "met": b["met"]}]
    if b.get("timing_claimed", True):
        lo, mid, hi = b.get("fmax_min_median_max_mhz") or [b["fmax_mhz"]] * 3
        met = sum(s["met"] for s in seeds)
        return (f"routed at the board's {b['clock_mhz']:g} MHz: met on {met} of "
                f"{len(seeds)} seeds, Fmax {lo:.1f} / {mid:.1f} / {hi:.1f} MHz (min / median / "
                f"max), seed {b['seed']} packed ({b['fmax_mhz']:.1f} MHz)")
    return (f"{b['timing_note']} (the board's clock is {b['clock_mhz']:g} MHz; routed over "
            f"{len(seeds)} seeds, seed {b['seed']} packed)")


def bitstream_markdown(b: dict | None) -> list[str]:
    """The board bitstream's section (written by ``export-vhdl --board``), if built."""
    if not b:
        return []
    res = b["resources"]
    return ["## Board bitstream (measured)", "",
            f"{b['title']} ({b['part']}): the board top (UART at {b['baud']} baud, "
            f"{b['divisor']} clock cycles a bit) around this design, {timing_text(b)}; "
            + ", ".join(f"{k} {v['used']} of {v['available']}" for k, v in res.items())
            + f". Files: `{b['bitstream']}`" + (f", `{b['svf']}`" if b.get("svf") else "")
            + f". Flash: `{b['flash']}`.", "",
            "Built by: " + "; ".join(f"`{c}`" for c in b["commands"]), ""]


def route_markdown(r: dict) -> list[str]:
    """The place and route section: per seed, and the command that reproduces each."""
    if not r.get("ran"):
        return []
    lines = ["## Place and route (measured)", "",
             f"{r['part']} ({r['family']}), clock constraint {r['clock_mhz']:g} MHz, nextpnr "
             f"once per placer seed. Synthesis: `{r['synth_command']}`.", "",
             "| seed | Fmax (MHz) | slack (ns) | met | routing share of the critical path | "
             "pin to register, register to pin (ns) | " + " | ".join(r["resources"]) + " |",
             "|---|---|---|---|---|---|" + "---|" * len(r["resources"])]
    for x in r["seeds"]:
        share = f"{x['routing_share']:.2f}" if "routing_share" in x else "-"
        pins = (f"{x['input_path_ns']:.2f}, {x.get('output_path_ns', 0.0):.2f}"
                if "input_path_ns" in x else "-")
        lines.append(f"| {x['seed']} | {x['fmax_mhz']:.2f} | {x['slack_ns']:.2f} | "
                     f"{'yes' if x['met'] else '**no**'} | {share} | {pins} | "
                     + " | ".join(f"{v['used']} of {v['available']}"
                                  for v in x["resources"].values()) + " |")
    lat = r["latency_us"]
    h = r.get("harness")
    pins_note = (
        f"The core's {h['port_bits']} port bits outnumber the package's {h['pins']} pins, so "
        f"it was routed inside a scan-chain harness (`{h['file']}`, `hdl_gen/rtl/harness.py`): "
        "every data port from or into a register of the harness, so every path into and "
        "out of the core is register to register and inside Fmax; the pin paths are the "
        "harness's scan and control pins. The LUT and register counts include the "
        f"harness's {h['registers']} registers." if h else
        "The pin paths are outside it: the bare core's ports are the device's pads here, "
        "with their buffers; in a board top (`--board`) they are registers.")
    lines += ["", "Fmax is the clock's register-to-register figure. " + pins_note, "",
              f"Latency {lat['at_the_constraint']:.3f} us at the constraint clock "
              f"({lat['at_the_slowest_seed']:.3f} us at the slowest seed's Fmax)"
              + (f"; {r['margin_us']:.1f} us of the {r['control_period_us']:.0f} us control "
                 "period to spare." if "margin_us" in r else "."), "",
              "Each seed again: " + "; ".join(f"`{x['command']}`" for x in r["seeds"][:1])
              + " (the other seeds change `--seed`).", ""]
    return lines


def terminal_table(report: dict) -> str:
    """The report for the terminal: the routed device's line first, the Spartan-3E fit
    line, then the paper's figures."""
    s = report["synthesis"]
    head = route.line(report.get("route", {"ran": False, "reason": "not in this report"}))
    head += "\n" + proof_line(report.get("proofs", {}))
    head += "".join(f"\n{line}" for line in stale_lines(report))
    if not s["ran"]:
        return f"{head}\n{fit_line(report)}\nsynthesis not produced: {s['reason']}"
    rows = paper_rows(report)
    width = max(len(r[0]) for r in rows)
    out = [head, fit_line(report),
           f"{'figure':<{width}}  {'ours (XA3S1600E, est.)':<30}  {'paper':<10}  meets"]
    out += [f"{r:<{width}}  {o:<30}  {p:<10}  {m}" for r, o, p, m in rows]
    routed = routed_paper_rows(report)
    if routed:
        out.append(f"post-route ({report['route']['part']}, slowest seed) against the "
                   f"paper: {sum(m for _f, _o, m in routed)} of 5 met ("
                   + ", ".join(f"{f} {o}{'' if m else ' MISSED'}" for f, o, m in routed) + ")")
    if not report["timing"]["ran"]:
        out.append(f"timing not produced: {report['timing']['reason']}")

    o = report.get("smc_only")
    if o and o["ran"]:
        su = o["summary"]
        out.append(f"SMC-only datapath of the same configuration (like for like): {su['LUTs']} "
                   f"LUTs, {su['MULT18X18']} MULT18X18, {su['flip-flops']} registers, "
                   f"{o['fmax_mhz']:.1f} MHz (est.), {o['computation_time_us']:.3f} us")
    return "\n".join(out)
