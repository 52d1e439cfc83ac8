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
from pathlib import Path

import yaml

from hdl_gen.design.regmap import gain_stride
from hdl_gen.flow import stages
from hdl_gen.flow.stages import record
from hdl_gen.rtl.convert import Design
from hdl_gen.rtl.top import ENTITY, INTERFACE
from pumactl.io import files, jobs
from pumactl.spec import Scenario, config_hash, resolved_dict


def export(scenario: Scenario, out: Path, *, source: str = "<scenario>", n_vectors: int = 2000,
           check: bool = True, seed: int = 0, progress=print) -> dict:
    """Write the export folder ``out`` (its first stages: convert, vectors, simulate);
    return its manifest.

    Parameters
    ----------
    n_vectors : int
        Test vectors written for the testbench (and run in GHDL when ``check``).
    check : bool
        Run the testbench in GHDL when it is installed.
    """
    design = Design.from_scenario(scenario, source)  # one the hdl section refuses: nothing written
    # claimed (an export never deletes a user's folder, nor shares one with another process)
    with jobs.claimed(Path(out)) as out, files.staged_folder(out) as tmp:
        # first: a stage run again alone reads the scenario from here
        (tmp / "config.resolved.yaml").write_text(
            yaml.safe_dump(resolved_dict(scenario), sort_keys=False), encoding="utf-8")
        for name in stages.FRONT:
            stages.run(name, tmp, progress=progress, scenario=scenario, source=source,
                       design=design, n_vectors=n_vectors, seed=seed, check=check)
        manifest = manifest_of(scenario, design, source, tmp)
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
        (tmp / "README.md").write_text(readme(design, manifest))
    return manifest


def manifest_of(scenario: Scenario, design: Design, source: str, folder: Path) -> dict:
    """The manifest of an export folder whose first stages have run: formats, latency,
    ports, config hash, the checks, and the ``flow`` ledger of the stages."""
    convert, vectors = (stages.read(folder, s).result for s in ("convert", "vectors"))
    report = convert["elaboration"]
    simulated = stages.read(folder, "simulate").result
    checks = {k: simulated[k] for k in ("ghdl", "icarus") if k in simulated}
    return {
        "entity": ENTITY, "config_hash": config_hash(scenario), "source": source,
        "architecture": design.architecture, "pipeline": design.pipeline,
        "gains": design.gains, "latency_cycles": report["latency_cycles"],
        "initiation_interval_cycles": report["initiation_interval_cycles"],
        "stages": report["stages"], "formats": design.spec.describe(),
        "joints": design.spec.joints,
        "gain_port": {name: gain_stride(design.spec.joints) * i
                      for i, name in enumerate(design.spec.gains)},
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
        "vectors": {k: vectors[k] for k in ("count", "seed", "saturations")},
        "checks": checks,
        "probes": convert["probes"],
        "flow": record.ledger(folder, stages.FRONT),
    }


def readme(design: Design, manifest: dict) -> str:
    f = design.spec.formats
    rows = "\n".join(f"| {k} | {v.width} | {v.frac} | {v.lsb:.3g} | {v.max_value:.6g} |"
                     for k, v in f.items())
    n = design.spec.joints
    stride = gain_stride(n)
    gains = "\n".join(f"| {name} | {stride * i} + joint | "
                      f"{design.spec.gain_formats[name].describe()} "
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
  is one control period ({5 * n} input codes, {n} expected torque codes from the integer model),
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
| gain | address | format | reset codes (joints 1..{n}) |
|---|---|---|---|
{gains}
"""
