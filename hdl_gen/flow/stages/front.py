"""The export's first stages, run in its staged folder: convert, vectors, simulate."""

from __future__ import annotations

import shutil

from hdl_gen.checks import ghdl, icarus
from hdl_gen.checks import vectors as vector_files
from hdl_gen.flow.stages.context import Context
from hdl_gen.rtl.convert import convert as convert_design
from hdl_gen.rtl.top import ENTITY
from hdl_gen.toolchain import tools

OPERATOR_KINDS = ("multipliers", "adders", "muxes", "pipeline register bits",
                  "delay register bits", "state register bits", "consequent memory bits")


def operator_table(report: dict) -> str:
    """Markdown table of the operator counts per block (``operators.md``)."""
    kinds = OPERATOR_KINDS
    lines = ["| block | " + " | ".join(kinds) + " |", "|---" * (len(kinds) + 1) + "|"]
    totals = dict.fromkeys(kinds, 0)
    for blk, counts in report["blocks"].items():
        lines.append(f"| {blk} | " + " | ".join(str(counts.get(k, 0)) for k in kinds) + " |")
        for k in kinds:
            totals[k] += counts.get(k, 0)
    lines.append("| **total** | " + " | ".join(f"**{totals[k]}**" for k in kinds) + " |")
    rb = report["register_bits"]
    if report.get("hardware"):
        hw, sched = report["hardware"], report["schedule"]
        lines += ["", "The counts above are operations per sample "
                  f"({sched['passes']} joints). Serial "
                  f"hardware: {report['hardware_multipliers']} multiplier(s) (utilisation "
                  f"{100 * sched['multiplier_utilisation']:.0f} %), "
                  + ", ".join(f"{k} {v}" for k, v in sorted(hw.items()))
                  + f"; {sched['pass_cycles']} cycles per joint pass, {sched['passes']} passes."]
    lines += ["", f"Register bits outside the datapath: inputs {rb['inputs']}, gains "
              f"{rb['gains']}, outputs {rb['outputs']}.",
              f"Latency {report['latency_cycles']} cycles from the start edge to valid; "
              f"a new sample every {report['initiation_interval_cycles']} cycles."]
    return "\n".join(lines) + "\n"


def convert(ctx: Context) -> dict:
    """The design in VHDL and Verilog; the elaboration (operators, stages, latency) and
    the Verilog names of the signals the proofs read."""
    design = ctx.design
    ctx.progress("converting to VHDL and Verilog (MyHDL)")
    elaboration = convert_design(design, ctx.folder, "VHDL")
    probes = convert_design(design, ctx.folder, "Verilog")["probes"]  # proofs read the Verilog
    elaboration.pop("probes", None)
    (ctx.folder / "operators.md").write_text(operator_table(elaboration))
    return {"ran": True, "elaboration": elaboration, "probes": probes}


def _timing(ctx: Context) -> dict:
    e = ctx.earlier("convert")
    if e is None:
        raise ValueError(f"{ctx.folder}: the convert stage has not run")
    return {"latency": e["elaboration"]["latency_cycles"],
            "interval": e["elaboration"]["initiation_interval_cycles"]}


def vectors(ctx: Context) -> dict:
    """The integer model's test vectors and the two self-checking testbenches."""
    spec = ctx.design.spec
    earlier = ctx.earlier("vectors") or {}  # run again alone: as many as before
    count = int(ctx.option("n_vectors") or earlier.get("count", 2000))
    seed = int(ctx.option("seed") if ctx.option("seed") is not None else earlier.get("seed", 0))
    ctx.progress(f"writing {count} test vectors from the integer model")
    inputs = vector_files.make_inputs(spec, count, seed)
    expected = vector_files.expected(spec, inputs)
    vector_files.write_vector_file(ctx.folder / "vectors.txt", inputs, expected["tau"])
    timing = _timing(ctx)
    (ctx.folder / f"tb_{ENTITY}.vhd").write_text(ghdl.testbench_vhdl(spec, ENTITY, **timing))
    (ctx.folder / f"tb_{ENTITY}.v").write_text(icarus.testbench_verilog(spec, ENTITY,
                                                                        **timing))
    return {"ran": True, "count": count, "seed": seed,
            "saturations": expected["saturations"]}


def _simulated(tool: str, what: str, label: str, progress, run) -> dict:
    """One simulator's check of the vectors: not run (the tool is missing), or its
    counts, ``passed``, and ``failed`` when the tool ran and broke."""
    found = tools.find(tool)
    if not found.found:  # the reason names an override that failed
        progress(f"not checked in {label}: {found.reason}")
        return {"ran": False, "reason": found.reason}
    progress(f"checking {what} against the vectors in {label}")
    result = run()
    return {"ran": result.ran, "vectors": result.vectors, "mismatches": result.mismatches,
            "latency": [result.latency, result.latency_max],
            "initiation_interval": [result.interval, result.interval_max],
            "timing_errors": result.timing_errors, "passed": result.passed,
            "reason": result.reason, "failed": result.failed}


def simulate(ctx: Context) -> dict:
    """The VHDL in GHDL and the Verilog (what is synthesised and flashed) in Icarus."""
    if not ctx.option("check", True):
        return {"ran": False, "reason": "skipped (--no-check)"}
    folder = ctx.folder
    checks = {"ghdl": _simulated(
        "ghdl", "the VHDL", "GHDL", ctx.progress, lambda: ghdl.run_testbench(
            folder, ENTITY, ["pck_myhdl_011.vhd", f"{ENTITY}.vhd"], f"tb_{ENTITY}.vhd"))}
    shutil.rmtree(folder / "ghdl-work", ignore_errors=True)
    checks["icarus"] = _simulated(
        "iverilog", "the Verilog", "Icarus", ctx.progress, lambda: icarus.run_testbench(
            folder, ENTITY, [f"{ENTITY}.v"], f"tb_{ENTITY}.v"))
    ran = any(c["ran"] for c in checks.values())
    return {"ran": ran, "reason": "" if ran else "no simulator found",
            "passed": all(c.get("passed", True) for c in checks.values() if c["ran"])
            and not any(c.get("failed") for c in checks.values()), **checks}
