"""The serial architecture: the op graph, its schedule, the RTL against the model, and the
device it targets (hdl_gen.design.graph, hdl_gen.rtl.serial, hdl_gen.catalog.devices)."""

from __future__ import annotations

import json
from collections import defaultdict

import numpy as np
import pytest

from hdl_gen.catalog import devices
from hdl_gen.checks.vectors import expected, make_inputs
from hdl_gen.design import graph
from hdl_gen.design.fixed import from_scenario
from hdl_gen.flow import ranges
from hdl_gen.rtl import serial
from hdl_gen.toolchain import synth, timing
from pumactl.spec import ConfigError, load
from tests.conftest import CONFIGS, require_ghdl

FPGA = CONFIGS / "fpga.yaml"
BUDGETS = (1, 2, 4, 8, 16)


def spec_for(*overrides):
    return from_scenario(load(FPGA, list(overrides)))


@pytest.fixture(scope="module")
def full_graph():
    return graph.record(spec_for())


def _ready(sched, v):
    return sched.ready_at(v)


@pytest.mark.parametrize("budget", BUDGETS)
def test_the_schedule_keeps_every_rule(full_graph, budget):
    s = graph.schedule(full_graph, budget)
    ops = [n for n in full_graph.nodes if n.kind not in graph.SOURCES]
    assert set(s.cycle) == {n.id for n in ops}
    # no more products per cycle than multipliers, each on a multiplier of the budget
    assert max(s.multiplies_per_cycle()) <= budget
    per_unit_cycle = defaultdict(int)
    for node_id, unit in s.unit.items():
        assert 0 <= unit < budget
        per_unit_cycle[(unit, s.cycle[node_id])] += 1
    assert max(per_unit_cycle.values()) == 1
    # an op starts when its operands are ready
    for n in ops:
        for a in n.args:
            assert s.cycle[n.id] >= _ready(s, a), (n.label, a.node.label)
    # one read per cycle on each consequent RAM, one write per cycle
    reads = defaultdict(int)
    for n in ops:
        if n.kind == "rule_read":
            reads[(n.params["bank"], s.cycle[n.id])] += 1
    assert max(reads.values()) == 1
    writes = defaultdict(int)
    for e, c in zip(full_graph.effects, s.effect_cycle, strict=True):
        assert c >= max(_ready(s, v) for v in (e.value, *e.args))
        assert c < s.length
        if e.kind == "rule_write":
            writes[(e.name, c)] += 1
        if e.kind == "update":  # written after every op that reads the old value
            readers = [s.cycle[n.id] for n in ops
                       if any(a.node.kind == "state" and a.node.label == e.name
                              for a in n.args)]
            assert c >= max(readers)
    assert max(writes.values()) == 1


def test_more_multipliers_never_lengthen_the_pass(full_graph):
    lengths = [graph.schedule(full_graph, m).length for m in BUDGETS]
    assert lengths == sorted(lengths, reverse=True)
    products = sum(n.kind == "mul" for n in full_graph.nodes)
    assert products == 48  # one joint: surface, switching, 3 estimators of 4 rules, filter
    assert lengths[0] >= products  # one multiplier: one product per cycle
    s8 = graph.schedule(full_graph, 8)
    assert serial.latency_cycles(s8) == 3 * s8.length


def test_the_graph_is_the_datapath(full_graph):
    """GraphOps counts the same operators as the other backends (one description)."""
    from hdl_gen.bittrue.model import NumpyOps, Registers
    from hdl_gen.design.datapath import joint_datapath

    spec = full_graph.spec
    probe = NumpyOps(spec, Registers(spec, 1), {k: np.zeros((1, 3), dtype=np.int64)
                                                for k in ("q", "q_d", "qd", "qd_d", "qdd_d")},
                     spec.gains, {}, record=True)
    joint_datapath(probe)
    assert {k: dict(v) for k, v in probe.counts.items()} == \
        {k: dict(v) for k, v in full_graph.counts.items()}


def test_devices_are_data_with_their_budgets():
    dev = devices.get("xa3s1600e")
    assert dev.budgets() == {"LUTs": 29504, "flip-flops": 29504, "MULT18X18": 36, "BRAM": 36}
    assert dev.bram_bits == 36 * 18 * 1024
    fits = dev.fits({"LUTs": 3000, "flip-flops": 2000, "MULT18X18": 37, "BRAM": 3})
    assert fits["LUTs"]["fits"] and not fits["MULT18X18"]["fits"]
    assert all(dev.sources.values())
    with pytest.raises(ConfigError, match=r"hdl.device: unknown device 'xc9'.*xa3s1600e"):
        load(FPGA, ["hdl.device=xc9"])
    assert load(FPGA, ["hdl.device=xc3s500e"]).hdl.device == "xc3s500e"


def test_the_fit_verdict_is_the_reports_first_line():
    from hdl_gen.flow import report

    rep = {"device": {"device": {"name": "XA3S1600E"}, "basis": "Yosys", "fits": False,
                      "resources": {"LUTs": {"used": 25859, "capacity": 29504,
                                             "fraction": 0.876, "fits": True},
                                    "MULT18X18": {"used": 141, "capacity": 36,
                                                  "fraction": 3.92, "fits": False}}}}
    line = report.fit_line(rep)
    assert line.startswith("DOES NOT FIT the XA3S1600E: MULT18X18 141 of 36")
    rep["device"]["fits"] = True
    rep["device"]["resources"]["MULT18X18"].update(used=8, fraction=0.22, fits=True)
    assert report.fit_line(rep).startswith("fits the XA3S1600E: yes")


def test_every_delay_has_its_source_and_status():
    rows = timing.delay_sources()
    assert {r["symbol"] for r in rows} == set(timing.DELAYS_S3E_4)
    for r in rows:
        assert r["source"] and r["ns"] > 0
        if r["symbol"] in ("T_BCKO", "T_BACK", "T_BDCK", "T_BECK", "T_BWCK"):  # block RAM: DS312
            assert r["confirmed"] and "Table 103" in r["source"] and "p. 139" in r["source"]
        else:  # the DS312 SLICE / multiplier tables are not in the stored copies
            assert not r["confirmed"] and "unconfirmed" in r["source"]
    log = ("Info: Critical path report for clock 'clk' (posedge -> posedge):\n"
           "Info: 7.54 ns logic, 9.59 ns routing\n\n"
           "Info: Critical path report for cross-domain path '<async>' -> 'clk':\n"
           "Info: 0.76 ns logic, 6.53 ns routing\n")
    split = timing.critical_path_split(log)
    assert split["critical_logic_ns"] == 7.54
    assert split["routing_share"] == pytest.approx(9.59 / 17.13)


def test_range_proposal_rules():
    assert ranges.nice_ceil(0.41234) == 0.413 and ranges.nice_ceil(6.7712) == 6.78
    assert ranges.nice_ceil(1234.5) == 1240.0
    spec = spec_for()
    f = spec.formats
    extremes = {"e": ("e", 1.0), "dq": ("dq", 0.004), "tau": ("tau", 100.0)}
    need = ranges.demands(extremes, 1000.0)
    assert need["q"] == (1.0, "e")
    assert need["qd"] == pytest.approx((4.0, "dq"))  # a difference velocity needs qd * dt
    proposal = ranges.propose(need, {k: 1.0 for k in ranges.RANGE_KEYS}, {"q": 3.2}, 1.25)
    assert proposal["q"] == 3.2          # never below the fuzzy universe
    assert proposal["tau"] == 125.0      # 1.25 x the largest seen
    assert proposal["s"] == 1.0          # not seen: the configured bound stays
    assert f["q"].width == 18


# --- the hardware (slow: MyHDL, GHDL, Yosys, closed loops) ------------------------------

@pytest.mark.slow
@pytest.mark.parametrize(("budget", "count"), [(8, 100), (1, 25)])
def test_the_serial_rtl_matches_the_model(budget, count):
    """MyHDL is pure Python: the default design runs 100 of the vectors here (10,000
    took 5.6 min of CI, 800 over 2 min) and the one-multiplier design (156 cycles a
    sample) 25; the VHDL that MyHDL emits runs 1,500 in GHDL for the default design
    (tests/test_hdl_ghdl.py) and 300 for the one-multiplier design
    (test_serial_on_one_multiplier_in_ghdl). The first vectors are the same."""
    from hdl_gen.checks.verify import simulate_rtl

    spec = spec_for()
    inputs = make_inputs(spec, count, seed=11)
    want = expected(spec, inputs)
    assert want["saturations"]["tau"] > 0 and want["saturations"]["sat"] > 0
    got = simulate_rtl(spec, inputs, architecture="serial", multipliers=budget)
    assert np.array_equal(got["tau"], want["tau"])
    sched = graph.schedule(graph.record(spec), budget)
    assert got["latency"] == serial.latency_cycles(sched)


@pytest.mark.slow
@pytest.mark.parametrize(("overrides", "gains"), [
    (["controller.estimators=[]"], "constant"),
    (["controller.velocity=difference", "controller.estimators=[F1]"], "runtime"),
    (["hdl.word_length=14", "hdl.gain_word_length=14", "controller.estimators=[F2]"],
     "constant"),
    (["hdl.widths={theta: 24}", "controller.estimators=[F3]"], "runtime"),
])
def test_serial_variants_match_the_model(overrides, gains):
    from hdl_gen.checks.verify import simulate_rtl

    spec = spec_for(*overrides)
    inputs = make_inputs(spec, 150, seed=5)
    got = simulate_rtl(spec, inputs, architecture="serial", multipliers=2, gains=gains)
    assert np.array_equal(got["tau"], expected(spec, inputs)["tau"])


@pytest.mark.slow
def test_serial_gain_writes_take_effect():
    from hdl_gen.bittrue.model import IntegerDatapath
    from hdl_gen.checks.verify import simulate_rtl
    from hdl_gen.design.fixed import GAINS

    spec = spec_for()
    inputs = make_inputs(spec, 15, seed=9)
    gains = {k: v.copy() for k, v in spec.gains.items()}
    gains["KD"][1] += 1000
    gains["gamma_dt"][0] += 999
    index = list(GAINS)
    writes = [(4 * index.index("KD") + 1, int(gains["KD"][1])),
              (4 * index.index("gamma_dt") + 0, int(gains["gamma_dt"][0]))]
    model = IntegerDatapath(spec, 1, gains)
    want = np.array([model.sample({n: inputs[n][k][None] for n in inputs})["tau"][0]
                     for k in range(15)])
    got = simulate_rtl(spec, inputs, gain_writes=writes, architecture="serial", multipliers=4)
    assert np.array_equal(got["tau"], want)
    assert not np.array_equal(want, expected(spec, inputs)["tau"])


@pytest.mark.slow
@pytest.mark.ghdl
def test_serial_on_one_multiplier_in_ghdl(tmp_path):
    """The default export (8 multipliers) is checked in tests/test_hdl_ghdl.py, in the
    closed loop too; here the other budget, on the first 300 of the same vectors (156
    cycles a sample: 3,000 took over 4 min of CI). The vectors run in one sequence
    through one instance, so the estimators' state carried from sample to sample is
    checked as the closed loop would carry it."""
    from hdl_gen.flow.export import export

    require_ghdl()
    manifest = export(load(FPGA, ["hdl.multipliers=1"]), tmp_path / "one",
                      n_vectors=300, seed=11, progress=lambda _t: None)
    g = manifest["checks"]["ghdl"]
    assert g["ran"] and g["vectors"] == 300 and g["mismatches"] == 0
    assert manifest["latency_cycles"] == 156 and manifest["initiation_interval_cycles"] == 157
    assert g["latency"] == [156, 156] and g["initiation_interval"] == [157, 157]
    assert g["timing_errors"] == 0


@pytest.mark.slow
@pytest.mark.yosys
def test_the_compact_full_controller_fits_3000_luts(tmp_path):
    """configs/fpga_compact.yaml: the full controller (three estimators, adaptation, the
    runtime gain port) in at most 3,000 LUTs of the XA3S1600E, inverters counted, on at
    most the paper's 27 MULT18X18, proven. (Its VHDL's bits are the integer model's by
    the same machinery the default design's GHDL test checks; the export checks them in
    GHDL, 2,000 vectors, docs/fpga.md.)"""
    from hdl_gen.flow import stages
    from hdl_gen.flow.export import export

    if synth.yosys_command() is None:
        pytest.fail(f"Yosys missing: {synth.YOSYS_HINT}")
    sc = load(CONFIGS / "fpga_compact.yaml")
    assert list(sc.controller.estimators) == ["F1", "F2", "F3"] and sc.hdl.gains == "runtime"
    folder = tmp_path / "compact"
    export(sc, folder, n_vectors=5, check=False, progress=lambda _t: None)
    rep = stages.back_end(folder, run_route=False, progress=lambda _t: None)
    s = rep["synthesis"]["summary"]
    assert s["LUTs"] <= 3000 and s["MULT18X18"] <= 27, s
    assert rep["proofs"]["proven"]


@pytest.mark.slow
@pytest.mark.yosys
def test_the_default_export_fits_the_papers_chip(tmp_path):
    """`pumactl export-vhdl`'s default: the full controller inside the XA3S1600E with at
    most the paper's 27 MULT18X18, the report's figures are Yosys' own, and the control
    properties are proven."""
    from hdl_gen.flow import report, stages
    from hdl_gen.flow.export import export

    if synth.yosys_command() is None:
        pytest.fail(f"Yosys missing: {synth.YOSYS_HINT}")
    folder = tmp_path / "fpga"
    export(load(FPGA), folder, n_vectors=10, check=False, progress=lambda _t: None)
    rep = stages.back_end(folder, run_route=False, progress=lambda _t: None)
    d = rep["device"]
    assert d["fits"] is True and d["device"]["name"] == "XA3S1600E"
    s = rep["synthesis"]["summary"]
    assert s["MULT18X18"] <= 27 and s["MULT18X18"] == 8
    lines = (folder / "report.md").read_text().splitlines()
    assert lines[0].startswith("# Resource report: not placed and routed: skipped")
    assert lines[2].startswith("Spartan-3E: fits the XA3S1600E: yes")
    assert d["latency_us"] < d["control_period_us"]
    p = rep["proofs"]
    assert p["ran"] and p["proven"] and p["induction_length"] == 1, p
    manifest = json.loads((folder / "manifest.json").read_text())
    text = (folder / "pumactl_controller.v").read_text()
    probes = manifest["probes"]
    for key in ("busy", "clearing", "clear_addr", "running", "cyc", "jid"):
        assert f" {probes[key][0]};" in text  # a declared register of the module
    assert len(probes["gains"]) == 15  # five gains, three joints: the copies the datapath reads
    # the report's figures against Yosys' own stat output in the folder
    cells = synth.cells_from_stat(json.loads((folder / "stat.json").read_text()),
                                  "pumactl_controller")
    # the LUT cells, plus the inverters in front of a carry chain, a LUT each
    assert sum(cells.get(f"LUT{i}", 0) for i in range(1, 5)) + s["INV (a LUT each)"] == s["LUTs"]
    assert s["INV (a LUT each)"] <= cells.get("INV", 0)
    assert cells["MULT18X18"] == s["MULT18X18"]
    # the like-for-like SMC-only row is built beside it, from its own Yosys run
    smc = rep["smc_only"]
    assert smc["ran"] and smc["summary"]["MULT18X18"] == 4
    logged = synth.cells_from_log((folder / "smc_only" / "yosys.log").read_text())
    assert smc["summary"]["LUTs"] == (sum(logged.get(f"LUT{i}", 0) for i in range(1, 5))
                                      + smc["summary"]["INV (a LUT each)"])
    assert [r[0] for r in report.comparison_rows(rep)] == [
        "paper (XA3S1600E)", "this design (with the fuzzy estimators)",
        "its SMC-only datapath (like for like)"]
    assert "like for like" in (folder / "report.md").read_text()


@pytest.mark.slow
def test_the_committed_ranges_came_from_hdl_ranges(tmp_path):
    """configs/fpga.yaml's hdl.ranges is what `pumactl hdl-ranges` proposes for it from
    its default sweep of 256 runs (the proposal reproduces itself), with no clamp but
    the ones by design. The integer closed loop runs compiled, extremes included."""
    from pumactl.spec import shipped

    result = ranges.run(FPGA, shipped.path("sweeps/hdl_ranges.yaml"), tmp_path / "r",
                        progress=lambda _t: None)
    assert result["runs"] == 256
    # every range was measured (a recording that silently stopped once made the proposal
    # the configured ranges, a fixed point of nothing)
    assert set(result["demand"]) == set(ranges.RANGE_KEYS), result["demand"]
    committed = load(FPGA).hdl.ranges
    assert result["proposed"] == {k: getattr(committed, k) for k in ranges.RANGE_KEYS}
    by_design = {"sat"} | {f"{n}.d" for n in ("q", "F1", "F2", "F3")}
    assert not {k for k, v in result["saturations_proposed"].items() if v} - by_design
    assert result["rms_fixed_proposed"] == pytest.approx(result["rms_float"], rel=0.01)


@pytest.mark.parametrize("overrides", [[], ["controller.estimators=[]", "hdl.gains=constant"],
                                       ["controller.velocity=difference"]])
def test_the_range_proof_holds_for_any_codes(overrides):
    """Every narrowing the proof exempts from saturation stays in range for random codes
    over the ports' whole width, random gain registers, random state and consequents
    (the hardware of those narrowings has no clamp, so this is what makes it safe)."""
    from hdl_gen.bittrue.model import IntegerDatapath
    from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS

    spec = spec_for(*overrides)
    gains_kind = "constant" if "hdl.gains=constant" in overrides else "runtime"
    proven = graph.proven_labels(spec, gains_kind)
    assert proven  # the corner products, at least
    rng = np.random.default_rng(1)
    n = 4000

    def codes(fmt, shape):
        half = 1 << (fmt.width - 1)
        return rng.integers(-half, half, size=shape)

    gains = spec.gains if gains_kind == "constant" else {
        k: codes(spec.gain_formats[k], (n, 3)) for k in spec.gains}
    dp = IntegerDatapath(spec, n, gains)
    for _ in range(3):  # random state and consequents, then a sample
        for name, value in list(dp.registers.state.items()):
            dp.registers.state[name] = codes(spec.formats.get(name, spec.formats["q"]),
                                             value.shape)
        th = spec.formats["theta"]
        for bank in dp.registers.theta.values():
            bank[...] = rng.integers(th.lo_int, th.hi_int + 1, size=bank.shape)
        dp.sample({k: codes(spec.formats[INPUT_FORMATS[k]], (n, 3)) for k in INPUTS})
    hit = {k: int(v.sum()) for k, v in dp.saturations.items() if k in proven}
    assert hit and not any(hit.values()), hit
    # and the proof is not vacuous: the labels it does not exempt do clamp here
    assert any(int(v.sum()) for k, v in dp.saturations.items() if k not in proven)
