"""The stages after the export folder exists: synthesis, proofs, route, the routed
netlist's simulation, the Spartan-3E estimate and the SMC-only row.

Each body returns its section of the report (``ran``, and ``reason`` when it did not
run). The options ``run_synthesis`` (``--no-synth`` makes it False) and ``run_route``
gate the ones that need Yosys and nextpnr.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from hdl_gen.catalog import targets
from hdl_gen.checks import gatelevel as gate_sim
from hdl_gen.checks import proof
from hdl_gen.design.fixed import from_scenario
from hdl_gen.flow.stages.context import Context
from hdl_gen.rtl import harness as harness_rtl
from hdl_gen.rtl.convert import Design, convert
from hdl_gen.rtl.top import ENTITY
from hdl_gen.toolchain import route as router
from hdl_gen.toolchain import synth, timing

SKIPPED = "skipped (--no-synth)"


def _needs(ctx: Context, stage: str, what: str) -> dict | None:
    """None when ``stage``'s record ran; else the section saying this one needs it."""
    earlier = ctx.section(stage, f"the {stage} stage has not run")
    if earlier.get("ran"):
        return None
    return {"ran": False, "reason": f"needs the {what}: {earlier.get('reason')}"}


def synthesise(ctx: Context) -> dict:
    """Yosys ``synth_xilinx -family xc3se`` on the export's Verilog."""
    if not ctx.option("run_synthesis", True):
        return {"ran": False, "reason": SKIPPED}
    ctx.progress("synthesising with Yosys")
    return synth.synthesize(ctx.folder, ENTITY)


def prove(ctx: Context) -> dict:
    """The control properties of :mod:`hdl_gen.checks.proof`, proven on the exported
    Verilog by Yosys' temporal induction (with synthesis: both need Yosys)."""
    if not ctx.option("run_synthesis", True):
        return {"ran": False, "reason": SKIPPED}
    manifest = ctx.manifest
    if not manifest.get("probes"):
        return {"ran": False, "reason": "the manifest names no probes: export again"}
    ctx.progress("proving latency, interval, liveness, the gains' hold and the sequencer's "
                 "states (Yosys sat -tempinduct)")
    result = proof.prove(ctx.folder, ENTITY, manifest["probes"], manifest["latency_cycles"],
                         ["tau_0", "tau_1", "tau_2"])
    return {**result.as_dict(), "latency_cycles": manifest["latency_cycles"],
            "initiation_interval_cycles": manifest["initiation_interval_cycles"]}


def route(ctx: Context) -> dict:
    """Place and route on the real device, once per seed (:func:`hdl_gen.toolchain.route.
    route`); the latency in us and the control period's margin at the constraint clock,
    and at the slowest seed's Fmax."""
    if not ctx.option("run_route", True):
        return {"ran": False, "reason": "skipped"}
    missing = _needs(ctx, "synthesise", "synthesis")
    if missing:
        return missing
    from hdl_gen.design.spec import RouteSpec

    manifest, folder = ctx.manifest, ctx.folder
    default = RouteSpec()  # a manifest written before hdl.route existed
    spec = {"target": default.target, "clock_mhz": default.clock_mhz, "seeds": default.seeds,
            **manifest.get("route", {})}
    target = targets.TARGETS[spec["target"]]
    core = from_scenario(ctx.scenario)
    harness = None
    if target.pins and harness_rtl.port_bits(core) > target.pins:  # out of context
        harness = f"{harness_rtl.HARNESS}.v"
        (folder / harness).write_text(harness_rtl.verilog(core), encoding="utf-8")
        ctx.progress(f"the core's {harness_rtl.port_bits(core)} port bits outnumber the "
                     f"{target.part}'s {target.pins} pins: routing it inside a scan-chain "
                     f"harness ({harness})")
    out = router.route(folder, ENTITY, target, spec["clock_mhz"], spec["seeds"],
                       progress=ctx.progress, harness=harness)
    if out["ran"] and harness is not None:
        out["harness"] = {"file": harness, "port_bits": harness_rtl.port_bits(core),
                          "pins": target.pins, "registers": harness_rtl.registers(core)}
    if out["ran"]:
        for seed in out["seeds"]:  # the logic / routing split of its critical path
            log = folder / f"route-{spec['target']}-seed{seed['seed']}.log"
            seed.update(timing.critical_path_split(log.read_text() if log.exists() else ""))
        latency = manifest["latency_cycles"]
        rate = manifest.get("control_rate_hz")
        at_clock = latency / spec["clock_mhz"]
        out["latency_us"] = {"at_the_constraint": at_clock,
                             "at_the_slowest_seed": latency / out["fmax_mhz"]["min"]}
        if rate:
            out["control_period_us"] = 1e6 / rate
            out["margin_us"] = 1e6 / rate - at_clock
    return out


def gatelevel(ctx: Context) -> dict:
    """The routed netlist (ECP5) simulated on the export's vectors
    (:mod:`hdl_gen.checks.gatelevel`)."""
    r = ctx.section("route", "the route stage has not run")
    if not r.get("ran"):
        return {"ran": False, "reason": f"needs the route: {r.get('reason')}"}
    target = targets.TARGETS.get(r.get("target", ""))
    netlist = router.gate_file(target) if target is not None else ""
    folder = ctx.folder
    if not netlist or not (folder / netlist).is_file():
        return {"ran": False, "reason": "the route's family has no gate-level models here"}
    config = folder / "config.resolved.yaml"
    if not config.is_file():
        return {"ran": False, "reason": f"{config.name} is not in the export folder"}
    # the export's own resolved config: the formats the testbench's ports take
    manifest = ctx.manifest
    return gate_sim.check(folder, ENTITY, from_scenario(ctx.scenario),
                          manifest["latency_cycles"], manifest["initiation_interval_cycles"],
                          netlist, ctx.progress)


def estimate(ctx: Context) -> dict:
    """The Spartan-3E *estimate* from the synthesised netlist and the computation time
    (latency cycles / estimated Fmax)."""
    missing = _needs(ctx, "synthesise", "synthesis")
    if missing:
        return missing
    est = timing.estimate_file(ctx.folder, ENTITY)
    latency = ctx.manifest["latency_cycles"]
    return {"ran": True, "spartan3e_estimate": est,
            "computation_time_us": latency / est["fmax_mhz"]}


def design_figures(design: Design, folder: Path) -> dict:
    """Verilog, Yosys and the timing estimate of one design, in ``folder``.

    Returns ``ran``; and when it ran ``summary`` (the Yosys figures), ``fmax_mhz``,
    ``latency_cycles``, ``multiplies`` and ``computation_time_us``; else ``reason``.
    """
    elaboration = convert(design, folder, "Verilog")
    syn = synth.synthesize(folder, ENTITY)
    latency = elaboration["latency_cycles"]
    out = {"latency_cycles": latency, "multiplies": len(elaboration["multiplies"])}
    if not syn["ran"]:
        return {**out, "ran": False, "reason": syn["reason"]}
    fmax = timing.estimate_file(folder, ENTITY)["fmax_mhz"]
    return {**out, "ran": True, "summary": syn["summary"], "fmax_mhz": fmax,
            "computation_time_us": latency / fmax}


def smc_only(ctx: Context) -> dict | None:
    """Synthesis and timing of the same configuration without the estimators (the kind
    of design the paper's VHDL shows), in ``smc_only/``; None (does not apply) for a
    design without estimators, or without synthesis."""
    if not ctx.option("run_synthesis", True) or not ctx.manifest["formats"]["estimators"]:
        return None
    from pumactl import spec

    resolved = ctx.folder / "config.resolved.yaml"
    if not resolved.is_file():
        return {"ran": False, "reason": "no config.resolved.yaml in the folder: export again"}
    ctx.progress("synthesising the SMC-only datapath too, for the like-for-like paper row")
    scenario = spec.load(resolved, ["controller.estimators=[]"])
    sub = ctx.folder / "smc_only"
    shutil.rmtree(sub, ignore_errors=True)
    sub.mkdir()
    return design_figures(Design.from_scenario(scenario), sub)
