"""``pumactl export-vhdl``: convert the controller and write everything a user needs.

The export folder holds::

    pumactl_controller.vhd, pck_myhdl_011.vhd   the design (VHDL, MyHDL's package)
    pumactl_controller.v                        the same design in Verilog (for synthesis)
    tb_pumactl_controller.vhd, vectors.txt      self-checking testbench + integer-model vectors
    manifest.json                               formats, latency, ports, config hash, checks
    config.resolved.yaml                        the scenario, every default filled in
    operators.md                                operator counts per block
    README.md                                   how to simulate (GHDL) and import (ISE, Vivado)

It is written into a temporary sibling folder and renamed at the end
(:func:`pumactl.io.files.staged_folder`), so an interrupted export leaves nothing
half-written; an existing folder with content is refused, never replaced.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import yaml

from hdl_gen.checks import ghdl, icarus, vectors
from hdl_gen.rtl.convert import Design, convert
from hdl_gen.rtl.top import ENTITY, INTERFACE
from hdl_gen.toolchain import tools
from pumactl.io import files, jobs
from pumactl.spec import Scenario, config_hash, resolved_dict


def operator_table(report: dict) -> str:
    """Markdown table of the operator counts per block."""
    kinds = ["multipliers", "adders", "muxes", "pipeline register bits", "delay register bits",
             "state register bits", "consequent memory bits"]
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
        lines += ["", "The counts above are operations per sample (three joints). Serial "
                  f"hardware: {report['hardware_multipliers']} multiplier(s) (utilisation "
                  f"{100 * sched['multiplier_utilisation']:.0f} %), "
                  + ", ".join(f"{k} {v}" for k, v in sorted(hw.items()))
                  + f"; {sched['pass_cycles']} cycles per joint pass, 3 passes."]
    lines += ["", f"Register bits outside the datapath: inputs {rb['inputs']}, gains "
              f"{rb['gains']}, outputs {rb['outputs']}.",
              f"Latency {report['latency_cycles']} cycles from the start edge to valid; "
              f"a new sample every {report['initiation_interval_cycles']} cycles."]
    return "\n".join(lines) + "\n"


def _simulated(tool: str, what: str, label: str, progress, run) -> dict:
    """One simulator's check of the vectors, as the manifest records it: not run (the
    tool is missing), or its counts, ``passed``, and ``failed`` when the tool ran and
    broke."""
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


def export(scenario: Scenario, out: Path, *, source: str = "<scenario>", n_vectors: int = 2000,
           check: bool = True, seed: int = 0, progress=print) -> dict:
    """Write the export folder ``out``; return its manifest.

    Parameters
    ----------
    n_vectors : int
        Test vectors written for the testbench (and run in GHDL when ``check``).
    check : bool
        Run the testbench in GHDL when it is installed.
    """
    design = Design.from_scenario(scenario, source)
    # claimed (an export never deletes a user's folder, nor shares one with another process)
    with jobs.claimed(Path(out)) as out, files.staged_folder(out) as tmp:
        progress("converting to VHDL and Verilog (MyHDL)")
        report = convert(design, tmp, "VHDL")
        probes = convert(design, tmp, "Verilog")["probes"]  # proofs read the Verilog
        progress(f"writing {n_vectors} test vectors from the integer model")
        inputs = vectors.make_inputs(design.spec, n_vectors, seed)
        expected = vectors.expected(design.spec, inputs)
        vectors.write_vector_file(tmp / "vectors.txt", inputs, expected["tau"])
        timing = {"latency": report["latency_cycles"],
                  "interval": report["initiation_interval_cycles"]}
        (tmp / f"tb_{ENTITY}.vhd").write_text(ghdl.testbench_vhdl(design.spec, ENTITY,
                                                                  **timing))
        (tmp / f"tb_{ENTITY}.v").write_text(icarus.testbench_verilog(design.spec, ENTITY,
                                                                     **timing))
        (tmp / "operators.md").write_text(operator_table(report))
        checks = {}
        if check:
            # the VHDL in GHDL; the Verilog (what is synthesised and flashed) in Icarus
            checks["ghdl"] = _simulated(
                "ghdl", "the VHDL", "GHDL", progress, lambda: ghdl.run_testbench(
                    tmp, ENTITY, ["pck_myhdl_011.vhd", f"{ENTITY}.vhd"], f"tb_{ENTITY}.vhd"))
            shutil.rmtree(tmp / "ghdl-work", ignore_errors=True)
            checks["icarus"] = _simulated(
                "iverilog", "the Verilog", "Icarus", progress, lambda: icarus.run_testbench(
                    tmp, ENTITY, [f"{ENTITY}.v"], f"tb_{ENTITY}.v"))
        manifest = {
            "entity": ENTITY, "config_hash": config_hash(scenario), "source": source,
            "architecture": design.architecture, "pipeline": design.pipeline,
            "gains": design.gains, "latency_cycles": report["latency_cycles"],
            "initiation_interval_cycles": report["initiation_interval_cycles"],
            "stages": report["stages"], "formats": design.spec.describe(),
            "gain_port": {name: 4 * i for i, name in enumerate(design.spec.gains)},
            "operators": report["blocks"], "multiplies": report["multiplies"],
            "register_bits": report["register_bits"],
            "max_intermediate_bits": report["max_intermediate_bits"],
            "hardware_multipliers": report.get("hardware_multipliers"),
            "schedule": report.get("schedule"),
            "device": scenario.hdl.device,
            "route": {"target": scenario.hdl.route.target,
                      "clock_mhz": scenario.hdl.route.clock_mhz,
                      "seeds": scenario.hdl.route.seeds},
            "control_rate_hz": float(scenario.controller.rate),
            "vectors": {"count": n_vectors, "seed": seed,
                        "saturations": expected["saturations"]},
            "checks": checks,
            "probes": probes,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        (tmp / "config.resolved.yaml").write_text(
            yaml.safe_dump(resolved_dict(scenario), sort_keys=False), encoding="utf-8")
        (tmp / "README.md").write_text(readme(design, manifest))
    return manifest


def readme(design: Design, manifest: dict) -> str:
    f = design.spec.formats
    rows = "\n".join(f"| {k} | {v.width} | {v.frac} | {v.lsb:.3g} | {v.max_value:.6g} |"
                     for k, v in f.items())
    gains = "\n".join(f"| {name} | {4 * i} + joint | {design.spec.gain_formats[name].describe()} "
                      f"| {', '.join(str(c) for c in design.spec.gains[name])} |"
                      for i, name in enumerate(design.spec.gains))
    g = manifest["checks"].get("ghdl", {})
    check = (f"GHDL: {g.get('vectors')} vectors, {g.get('mismatches')} mismatches"
             if g.get("ran") else f"GHDL check not run: {g.get('reason', 'disabled')}")
    return f"""# {ENTITY}: the FPGA controller exported by pumactl

Architecture **{design.architecture}**, pipeline **{design.pipeline}**, gains
**{design.gains}**; latency **{manifest['latency_cycles']} cycles** from the start edge to
`valid`. Config hash `{manifest['config_hash']}`. {check}.

## Files
- `{ENTITY}.vhd` and `pck_myhdl_011.vhd`: the design in VHDL (analyse the package first).
- `{ENTITY}.v`: the same design in Verilog, for synthesis flows that read Verilog.
- `tb_{ENTITY}.vhd` and `vectors.txt`: a self-checking testbench; each line of the vectors
  is one control period (15 input codes, 3 expected torque codes from the integer model),
  applied in order from reset.
- `manifest.json`: formats, gains, latency, operator counts, saturation counts of the vectors.
- `operators.md`: multipliers, adders, muxes and register bits per block.

## Simulate in GHDL
```
ghdl -a --std=08 pck_myhdl_011.vhd {ENTITY}.vhd tb_{ENTITY}.vhd
ghdl -e --std=08 tb_{ENTITY}
ghdl -r --std=08 tb_{ENTITY}
```
It prints `RESULT vectors=N mismatches=0 latency=L` and exits 0 when every torque matches.

## Import in Xilinx ISE or Vivado
Add `pck_myhdl_011.vhd` (library `work`) and `{ENTITY}.vhd` as design sources, set
`{ENTITY}` as top, and add `tb_{ENTITY}.vhd` as a simulation source with `vectors.txt` in
the simulator's working directory (VHDL-2008 for the testbench). The design uses only
`ieee.numeric_std`, synchronous logic on the rising edge of `clk` and a synchronous
active-high `reset`. Constrain `clk` to the target rate; every output is registered.

## Interface
```
{INTERFACE}```
Latency: {manifest['latency_cycles']} cycles; accept a new `start` when `ready` = 1.

### Data formats (signed two's complement, value = code x 2^-frac)
| signal | bits | frac | LSB | max |
|---|---|---|---|---|
{rows}

### Gain registers
| gain | address | format | reset codes (joints 1..3) |
|---|---|---|---|
{gains}
"""
