"""The control properties proven on the emitted Verilog (hdl_gen.checks.proof), and a design one
cycle off failing them."""

from __future__ import annotations

import pytest
from myhdl import always, block

from hdl_gen.checks import proof
from hdl_gen.rtl import top
from hdl_gen.rtl.convert import Design, convert
from hdl_gen.rtl.top import ENTITY
from pumactl.spec import load
from tests.conftest import CONFIGS

pytestmark = [pytest.mark.yosys, pytest.mark.slow]  # MyHDL conversion and Yosys: seconds each

TAUS = ["tau_0", "tau_1", "tau_2"]


def design(*overrides) -> Design:
    return Design.from_scenario(load(CONFIGS / "fpga.yaml", list(overrides)))


def prove(tmp_path, d: Design, **kwargs) -> tuple[proof.ProofResult, dict]:
    report = convert(d, tmp_path, "Verilog")
    return proof.prove(tmp_path, ENTITY, report["probes"], report["latency_cycles"], TAUS,
                       **kwargs), report


@pytest.mark.parametrize("architecture", ["parallel", "shared"])
def test_the_pipelined_architectures_are_proven(tmp_path, architecture):
    result, _ = prove(tmp_path, design("controller.estimators=[]",
                                       f"hdl.architecture={architecture}"))
    assert result.ran and result.proven, result


@block
def late_handshake(clk, reset, load, done, busy, valid):
    """The mutant: valid (and ready) one cycle late, as an extra register would make them."""
    from myhdl import Signal
    late = Signal(bool(0))

    @always(clk.posedge)
    def control():
        if reset:
            busy.next = 0
            valid.next = 0
            late.next = 0
        else:
            late.next = done
            valid.next = late
            if load:
                busy.next = 1
            elif late:
                busy.next = 0

    return control


def test_the_held_input_smc_datapath_is_proven_and_its_late_mutant_fails(tmp_path,
                                                                        monkeypatch):
    """configs/fpga_smc.yaml: no input registers, stage 0 valid in the accepting cycle
    (the proof's valid pipeline starts a cycle early); one cycle late, it fails."""
    d = Design.from_scenario(load(CONFIGS / "fpga_smc.yaml"))
    for name in ("held", "late"):
        (tmp_path / name).mkdir()
    result, report = prove(tmp_path / "held", d)
    assert result.ran and result.proven, result
    assert report["latency_cycles"] == 5 and report["probes"]["stage_offset"] == 1
    monkeypatch.setattr(top, "handshake", late_handshake)
    late, _ = prove(tmp_path / "late", d)
    assert late.ran and not late.proven


def test_a_design_one_cycle_late_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(top, "handshake", late_handshake)
    result, _ = prove(tmp_path, design("controller.estimators=[]"))  # serial, no RAMs
    assert result.ran and not result.proven


def test_the_late_design_has_a_counterexample_one_latency_after_reset(tmp_path, monkeypatch):
    monkeypatch.setattr(top, "handshake", late_handshake)
    # no clearing sweep, 4 cycles of latency: a short counterexample, found in seconds
    d = design("controller.estimators=[]", "hdl.architecture=parallel")
    report = convert(d, tmp_path, "Verilog")
    latency = report["latency_cycles"]
    result = proof.prove(tmp_path, ENTITY, report["probes"], latency, TAUS,
                         bmc_depth=latency + 3)
    assert result.ran and not result.proven and result.reason == "a counterexample exists"
    # reset (step 1), a start accepted at the edge ending step 2, valid due L edges later
    assert result.failed_step == latency + 3
    assert "latency" in result.properties


def test_a_claimed_latency_one_cycle_short_fails(tmp_path):
    d = design("controller.estimators=[]")
    report = convert(d, tmp_path, "Verilog")
    result = proof.prove(tmp_path, ENTITY, report["probes"], report["latency_cycles"] - 1,
                         TAUS)
    assert result.ran and not result.proven


@block
def direct_gain_register(clk, reset, we, addr, data, load, q, used, address, code):
    """The mutant: the datapath reads the written register itself, as it once did."""
    @always(clk.posedge)
    def reg():
        if reset:
            q.next = code
            used.next = code
        elif we and addr == address:
            q.next = data
            used.next = data

    return reg


def test_a_gain_write_during_a_sample_would_change_it_without_the_copies(tmp_path,
                                                                          monkeypatch):
    """The datapath's gain copies are what the proof holds still; with the datapath reading
    the written registers directly, the gains property fails."""
    monkeypatch.setattr(top, "gain_register", direct_gain_register)
    d = design("controller.estimators=[]", "hdl.architecture=parallel")
    report = convert(d, tmp_path, "Verilog")
    result = proof.prove(tmp_path, ENTITY, report["probes"], report["latency_cycles"], TAUS,
                         bmc_depth=report["latency_cycles"] + 3)
    assert result.ran and not result.proven and result.properties == ("gains",), result


def test_the_log_reader_needs_both_the_text_and_the_exit_status():
    ok = "Trying induction with length 1 **\nInduction step proven: SUCCESS!\n"
    assert proof.read_log(ok, 0).proven
    assert not proof.read_log(ok, 1).proven
    assert not proof.read_log("ERROR: No SAT model available for cell x\n", 1).ran


def test_a_yosys_that_writes_no_log_never_reads_an_earlier_proof(tmp_path, monkeypatch):
    from hdl_gen.toolchain import tools

    fake = tmp_path / "yosys"
    fake.write_text("#!/bin/sh\necho 'Yosys 0.55'\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PUMACTL_YOSYS", str(fake))
    tools.find.cache_clear()
    (tmp_path / f"{ENTITY}.v").write_text(f"module {ENTITY}; endmodule\n")
    (tmp_path / proof.LOG_FILE).write_text("Induction step proven: SUCCESS!\n")  # stale
    probes = {"busy": ["busy", 1], "clearing": ["clearing", 1], "clear_addr": ["ca", 1]}
    try:
        result = proof.prove(tmp_path, ENTITY, probes, 4, TAUS)
    finally:
        tools.find.cache_clear()
    assert not result.ran and not result.proven


# The mutants of the sign-off: hand edits of the exported Verilog, as a reviewer would
# make them. Each must fail its proof; the unedited designs are proven (above, and in the
# first two cases here).
MUTANTS = {
    "stuck clearing": ("fpga_smc.yaml", "assign clearing = 1'd0;", "assign clearing = 1'd1;",
                       "liveness"),
    "endless clear": ("fpga.yaml", "            clearing <= 0;", "            clearing <= 1;",
                      "liveness"),
    "dropped start": ("fpga_smc.yaml", "assign load = (start && (!busy) && (!clearing));",
                      "assign load = 1'b0;", "latency"),
    "ready late": ("fpga_smc.yaml", "assign ready = ((!busy) && (!clearing));",
                   "assign ready = ((!busy) && (!clearing) && (!valid));", "interval"),
}


def _exported(tmp_path, config: str):
    d = Design.from_scenario(load(CONFIGS / config))
    report = convert(d, tmp_path, "Verilog")
    return report


@pytest.mark.parametrize("mutant", sorted(MUTANTS))
def test_each_mutant_fails_its_proof_and_the_design_is_proven(tmp_path, mutant):
    config, before, after, broken = MUTANTS[mutant]
    report = _exported(tmp_path, config)
    args = (ENTITY, report["probes"], report["latency_cycles"], TAUS)
    clean = proof.prove(tmp_path, *args)
    assert clean.ran and clean.proven and "liveness" in clean.properties, clean
    source = (tmp_path / f"{ENTITY}.v").read_text()
    assert source.count(before) == 1, f"the mutant's line is not in the export: {before}"
    (tmp_path / f"{ENTITY}.v").write_text(source.replace(before, after))
    result = proof.prove(tmp_path, *args)
    assert result.ran and not result.proven, result
    if result.failed_step is not None:  # a counterexample names what it breaks
        assert broken in result.properties, result


def test_valid_early_against_the_claim_fails(tmp_path):
    """The design's valid one edge before the latency the proof is told (a claim one
    cycle long): the latency property fails."""
    report = _exported(tmp_path, "fpga_smc.yaml")
    result = proof.prove(tmp_path, ENTITY, report["probes"], report["latency_cycles"] + 1,
                         TAUS)
    assert result.ran and not result.proven


def test_a_datapath_reading_the_written_gain_register_fails(tmp_path):
    """The copies still held still (the induction's gains clause holds), but the datapath
    multiplies by the written register: the netlist fan-out check fails the proof."""
    report = _exported(tmp_path, "fpga.yaml")
    args = (ENTITY, report["probes"], report["latency_cycles"], TAUS)
    clean = proof.prove(tmp_path, *args)
    assert clean.proven and "gains" in clean.properties
    assert any("drive only their copies" in a for a in clean.assertions["gains"])
    (copy, _), (written, _) = report["probes"]["gains"][1], report["probes"]["gains_written"][1]
    path = tmp_path / f"{ENTITY}.v"
    lines = path.read_text().splitlines()
    edited = [line.replace(copy, written) if copy in line and not line.lstrip().startswith(
        ("reg ", f"{copy} <=")) else line for line in lines]
    assert edited != lines
    path.write_text("\n".join(edited) + "\n")
    result = proof.prove(tmp_path, *args)
    assert result.ran and not result.proven and result.properties == ("gains",)
    assert f"{written} drives" in result.reason and "not its copy" in result.reason


def _model_with_gains_at_start(spec, inputs, inflight):
    """The integer model's rule: a sample runs on the gains as they were at its start; a
    write during sample k's flight takes effect from sample k + 1."""
    import numpy as np

    from hdl_gen.bittrue.model import IntegerDatapath
    from hdl_gen.design.fixed import GAINS

    model = IntegerDatapath(spec, 1)
    names = list(GAINS)
    out = []
    for k in range(len(next(iter(inputs.values())))):
        codes = {n: v[k:k + 1] for n, v in inputs.items()}
        out.append(model.sample(codes)["tau"][0])
        for address, code in inflight.get(k, []):
            gi, j = divmod(address, 4)
            g = model.gains[names[gi]].reshape(-1, 3).copy()
            g[..., j] = code
            model.gains[names[gi]] = g.reshape(model.gains[names[gi]].shape)
    return np.array(out)


@pytest.mark.parametrize("mutant", [False, True])
def test_random_gain_writes_in_flight_follow_the_models_rule(monkeypatch, mutant):
    """Random gains written while samples are in flight (MyHDL RTL against the integer
    model, which captures the gains at each start): the design matches; the mutant
    whose datapath sees each write at once does not."""
    import numpy as np

    from hdl_gen.checks import verify
    from hdl_gen.checks.vectors import make_inputs
    from hdl_gen.design.fixed import GAINS, from_scenario

    scenario = load(CONFIGS / "fpga.yaml", ["controller.estimators=[]",
                                            "hdl.architecture=parallel"])
    spec = from_scenario(scenario)
    inputs = make_inputs(spec, 12, seed=4)
    rng = np.random.default_rng(9)
    inflight = {}
    for k in range(11):
        writes = []
        for _ in range(2):
            gi, j = int(rng.integers(len(GAINS))), int(rng.integers(3))
            name = list(GAINS)[gi]
            base = int(spec.gains[name][j]) or 1
            writes.append((4 * gi + j, int(base * rng.uniform(0.5, 1.5))))
        inflight[k] = writes
    if mutant:
        monkeypatch.setattr(top, "gain_register", direct_gain_register)
    got = verify.simulate_rtl(spec, inputs, inflight_writes=inflight,
                              architecture="parallel", pipeline="multipliers",
                              gains="runtime")["tau"]
    want = _model_with_gains_at_start(spec, inputs, inflight)
    if mutant:
        assert not np.array_equal(got, want)
    else:
        assert np.array_equal(got, want)
