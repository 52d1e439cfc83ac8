"""The SMC-only datapath built to the paper's five figures (configs/fpga_smc.yaml): held
inputs, floor rounding, registers at the multipliers' operands and products."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hdl_gen.checks.vectors import expected, make_inputs
from hdl_gen.checks.verify import simulate_rtl
from hdl_gen.design.fixed import from_scenario
from hdl_gen.rtl.convert import Design
from hdl_gen.toolchain import synth, tools
from pumactl.spec import ConfigError, load
from tests.conftest import CONFIGS

SMC = CONFIGS / "fpga_smc.yaml"


@pytest.mark.parametrize(("overrides", "why"), [
    (["controller.estimators=[F1]"], "estimators keep rules"),
    (["hdl.architecture=serial"], "architecture is serial"),
    (["controller.velocity=difference"], "keeps the last position"),
])
def test_held_inputs_need_a_stateless_parallel_datapath(overrides, why):
    with pytest.raises(ConfigError, match=f"hdl.inputs.*{why}"):
        from_scenario(load(SMC, overrides), str(SMC))


def test_the_smc_datapath_negates_the_surface_exactly():
    """The SMC-only datapath computes -s and no negation after the torque's sum: its s
    record is the negation of that -s, so it is s as the hardware rounds it."""
    spec = from_scenario(load(SMC, ["hdl.rounding=half_up"]))
    inputs = make_inputs(spec, 2_000, seed=2)
    out = expected(spec, inputs)
    q, q_d = (spec.formats["q"].to_float(inputs[k]) for k in ("q", "q_d"))
    qd, qd_d = (spec.formats["qd"].to_float(inputs[k]) for k in ("qd", "qd_d"))
    lam = spec.gain_values["lambda"]
    s = spec.formats["s"].to_float(out["s"])
    e, edot = q - q_d, qd - qd_d
    exact = edot + lam * e
    f = spec.formats
    # where no narrowing on the way clamps (e, edot, lambda e and s within their bounds)
    inside = ((np.abs(e) < 0.9 * f["e"].max_value) & (np.abs(edot) < 0.9 * f["qd"].max_value)
              & (np.abs(lam * e) < 0.9 * f["s"].max_value)
              & (np.abs(exact) < 0.9 * f["s"].max_value))
    assert inside.mean() > 0.2
    # two narrowings of at most one LSB each (lambda e, then s)
    assert np.max(np.abs(s - exact)[inside]) <= 2.5 * spec.formats["s"].lsb


@pytest.mark.slow  # MyHDL simulates in pure Python
def test_the_paper_sized_smc_datapath_matches_the_model():
    spec = from_scenario(load(SMC))
    options = Design.from_scenario(load(SMC)).options()
    assert options["input_mode"] == "held" and options["pipeline"] == "operands"
    inputs = make_inputs(spec, 300, seed=7)
    want = expected(spec, inputs)
    assert want["saturations"]["sat"] > 0 and want["saturations"]["s"] > 0
    got = simulate_rtl(spec, inputs, **options)
    assert np.array_equal(got["tau"], want["tau"])
    assert got["latency"] == 5  # e and edot, lambda e, s, sat and K_D s, W sat; tau


@pytest.mark.slow  # the export: GHDL, Yosys for both devices, the proof, one nextpnr seed
@pytest.mark.yosys
@pytest.mark.ghdl
def test_the_paper_sized_smc_export_meets_the_five_figures_on_the_ecp5(tmp_path):
    """All five of the paper's figures, post-route on the ECP5 and on the Spartan-3E
    estimate (its central value; the README gives its band)."""
    from hdl_gen.flow import stages
    from hdl_gen.flow.export import export

    for tool in ("yosys", "nextpnr-ecp5", "ghdl"):
        if not tools.find(tool).found:
            pytest.fail(f"{tool} is a pumactl dependency here")
    sc = load(SMC, ["hdl.route.seeds=1"])
    export(sc, tmp_path, n_vectors=300, progress=lambda _t: None)
    report = stages.back_end(tmp_path, progress=lambda _t: None)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["checks"]["ghdl"]["passed"] and manifest["checks"]["ghdl"]["mismatches"] == 0
    assert report["proofs"]["proven"]
    assert manifest["register_bits"]["inputs"] == 0
    paper = synth.PAPER
    r = report["route"]
    used = {k: v["used"]["max"] for k, v in r["resources"].items()}
    assert used["LUTs"] <= paper["LUTs"]
    assert used["registers"] <= paper["registers"]
    assert used["multipliers (MULT18X18D)"] <= paper["MULT18X18"]
    assert r["fmax_mhz"]["min"] >= paper["fmax_mhz"]
    assert r["latency_us"]["at_the_slowest_seed"] <= paper["computation_time_us"]
    est = report["device"]["resources"]
    assert est["LUTs"]["used"] <= paper["LUTs"]
    assert est["flip-flops"]["used"] <= paper["registers"]
    assert est["MULT18X18"]["used"] <= paper["MULT18X18"]
    assert report["timing"]["spartan3e_estimate"]["fmax_mhz"] >= paper["fmax_mhz"]
    assert report["timing"]["computation_time_us"] <= paper["computation_time_us"]
