"""The controller for n joints (configs/fpga_6dof.yaml: the 6-DOF PUMA 560): the joint
count from the plant, the register map and the frames for 6, the integer model, the
RTL of every architecture and the closed loop through the board, each against the
integer model bit for bit; and the 3-joint designs unmoved."""

from __future__ import annotations

import re

import numpy as np
import pytest

from hdl_gen.bittrue.model import IntegerDatapath
from hdl_gen.checks import vectors
from hdl_gen.design import regmap as rm
from hdl_gen.design.fixed import from_scenario
from pumactl.spec import load

from .conftest import CONFIGS, require_ghdl

SIX = CONFIGS / "fpga_6dof.yaml"
FPGA = CONFIGS / "fpga.yaml"


def six(*overrides):
    return from_scenario(load(SIX, list(overrides)))


def test_the_joint_count_comes_from_the_plant():
    assert six().joints == 6 and from_scenario(load(FPGA)).joints == 3
    assert all(len(codes) == 6 for codes in six().gains.values())


def test_the_map_for_six_joints_keeps_the_blocks_and_widens_the_gain_stride():
    lay = rm.layout(six())
    assert (lay.output_base, lay.gain_base, lay.gain_stride, lay.gain_span) == \
        (0x20, 0x40, 8, 64)
    regs = {r.name: r.address for r in rm.register_map(six())}
    assert [regs[f"q_{j}"] for j in range(6)] == list(range(6))
    assert regs["qdd_d_5"] == 29 and regs["tau_5"] == 0x25 and regs["status"] == 0x26
    assert regs["lambda_0"] == 0x40 and regs["KD_0"] == 0x48 and regs["gamma_dt_5"] == 0x65
    assert lay.output_block == (*(f"tau_{j}" for j in range(6)), "status")
    assert lay.max_words == 30   # one SAMPLE carries all 30 inputs
    # the 3-joint map is the one its page documents
    three = rm.layout(from_scenario(load(FPGA)))
    assert (three.output_base, three.gain_base, three.gain_stride, three.max_words) == \
        (rm.OUTPUT_BASE, rm.GAIN_BASE, 4, rm.MAX_WORDS)
    assert three.output_block == rm.OUTPUT_BLOCK


def test_the_one_byte_address_holds_16_joints_and_refuses_17():
    spec = six()

    def joints(n):
        return type(spec)(**{**spec.__dict__, "gains": {k: np.zeros(n, np.int64)
                                                        for k in spec.gains}})

    assert rm.layout(joints(16)).gain_base + rm.layout(joints(16)).gain_span == 0x100
    with pytest.raises(ValueError, match="17 joints need gain addresses up to 0x1FF; the "
                       "frame's address is one byte"):
        rm.layout(joints(17))


def test_the_frames_of_six_joints_take_2_mbaud_and_of_three_1_mbaud():
    assert rm.period_bytes(six()) == (96, 27)           # 5 + 30 x 3 + 1, 5 + 7 x 3 + 1
    assert rm.link_baud(six()) == 2_000_000             # 1.23 ms at 1 Mbaud: over the period
    assert rm.frame_seconds(six(), 2_000_000) == pytest.approx(615e-6)
    three = from_scenario(load(FPGA))
    assert rm.period_bytes(three) == (51, 18) and rm.link_baud(three) == 1_000_000
    with pytest.raises(ValueError, match="more than 80 % of the 0.25 ms control period"):
        rm.link_baud(six("controller.rate=4000"))


def test_the_compiled_model_is_the_numpy_model_for_six_joints():
    spec = six()
    inputs = vectors.make_inputs(spec, 300, seed=5)
    ref, fast = IntegerDatapath(spec, 1), IntegerDatapath(spec, 1, engine="numba")
    for k in range(300):
        codes = {n: inputs[n][k][None] for n in spec.law.inputs}
        a, b = ref.sample(codes), fast.sample(codes)
        assert np.array_equal(a["tau"], b["tau"]) and np.array_equal(a["s"], b["s"]), k
    assert {k: int(v.sum()) for k, v in ref.saturations.items()} == \
        {k: int(v.sum()) for k, v in fast.saturations.items()}


def test_the_compiled_closed_loop_is_the_python_loop_for_six_joints():
    from pumactl.batch import runner

    short = ["controller.arithmetic=fixed", "sim.duration=0.3"]
    fast = runner.run_scenario(load(SIX, short)).result
    ref = runner.run_scenario(load(SIX, [*short, "sim.engine=numpy"])).result
    assert fast.q.shape[-1] == 6
    # the torques bit for bit; the positions as the chain's compiled and numpy RK4 agree
    assert np.array_equal(fast.tau, ref.tau) and np.abs(fast.q - ref.q).max() < 1e-10


@pytest.mark.parametrize("architecture", ["serial", "shared", "parallel"])
def test_every_architecture_is_the_integer_model_for_six_joints(architecture):
    from hdl_gen.checks.verify import simulate_rtl
    from hdl_gen.rtl.convert import Design

    overrides = [f"hdl.architecture={architecture}"]
    if architecture != "serial":  # the pipelined ones, on the SMC-only datapath (quicker)
        overrides.append("controller.estimators=[]")
    design = Design.from_scenario(load(SIX, overrides))
    spec = design.spec
    inputs = vectors.make_inputs(spec, 12, seed=2)
    want = vectors.expected(spec, inputs)["tau"]
    got = simulate_rtl(spec, inputs, **design.options())
    assert got["tau"].shape == (12, 6) and np.array_equal(got["tau"], want)


def test_the_six_joint_core_names_its_ports_per_joint_and_three_keep_theirs():
    from hdl_gen.rtl.top import port_order

    order = port_order(six())
    assert order[5:11] == [f"q_{j}" for j in range(6)]
    assert order[-9:-3] == [f"tau_{j}" for j in range(6)]
    assert len(order) == 5 + 30 + 6 + 3
    three = port_order(from_scenario(load(FPGA)))
    assert three[5:8] == ["q_0", "q_1", "q_2"] and len(three) == 5 + 15 + 3 + 3


def test_hil_closes_the_loop_of_six_joints_through_an_emulated_board(tmp_path):
    from hdl_gen.host import hil
    from tests.board_emulator import BoardEmulator

    scenario = load(SIX, ["controller.arithmetic=fixed", "sim.duration=0.02"])
    spec = from_scenario(scenario)
    import serial

    with BoardEmulator(spec) as board:
        port = serial.Serial(board.port, baudrate=rm.link_baud(spec), timeout=0.05)
        try:
            outcome, hw = hil.run(scenario, hil.Link(port, timeout=1.0))
        finally:
            port.close()
    from hdl_gen.checks.cosim import model_closed_loop

    codes, q = model_closed_loop(scenario)   # the integer model's own loop, in Python
    assert np.array_equal(np.array(hw.tau_codes), codes) and codes.shape == (21, 6)
    assert np.array_equal(outcome.result.q, q) and board.samples == 21


@pytest.mark.slow  # GHDL and Icarus on 2,000 vectors of the 6-joint serial design: ~60 s
@pytest.mark.ghdl
def test_the_six_joint_export_is_bit_exact_in_ghdl_and_icarus(cli, tmp_path):
    import json

    require_ghdl()
    res = cli("export-vhdl", SIX, "--out", tmp_path / "x", "--no-synth")
    assert res.returncode == 0, res.stderr
    assert "GHDL: 2000 vectors, bit-exact with the integer model" in res.stdout
    assert "Icarus: 2000 vectors, bit-exact with the integer model" in res.stdout
    manifest = json.loads((tmp_path / "x" / "manifest.json").read_text())
    assert manifest["joints"] == 6 and manifest["latency_cycles"] == 6 * 22
    assert manifest["gain_port"]["KD"] == 8


@pytest.mark.slow  # GHDL runs the 6-joint board top for 200 periods: ~2 min
@pytest.mark.ghdl
def test_the_six_joint_board_closes_the_loop_through_its_uart_for_200_periods(tmp_path):
    """GHDL runs the 6-joint board top's VHDL, at a bit time of 4.5 cycles (the
    accumulator UART a 25 MHz board has at 2 Mbaud); `pumactl hil`'s own host code drives
    it over a pty with the 6-DOF chain plant on the host; one request byte and one reply
    byte are corrupted on the wire and retried; every torque code is the integer model's
    closed loop's."""
    from fractions import Fraction

    from hdl_gen.checks.board_cosim import run_board_cosim

    require_ghdl()
    # request byte 150: a data byte of the second SAMPLE (96 bytes each, after the
    # 6-byte READ of the id); reply byte 300: a data byte of a later SAMPLE's reply
    # (27 bytes each, after the id's 15)
    result = run_board_cosim(SIX, ["sim.duration=0.199"], 200, tmp_path / "board",
                             corrupt_request_byte=150, corrupt_reply_byte=300,
                             divisor=Fraction(9, 2))
    assert result["periods"] == 200 and result["identical_to_model_closed_loop"]
    assert result["corrupted"] == {"request": True, "reply": True}
    link = result["link"]
    assert link["frames"] == 201 and link["retries"] == 2 and link["timeouts"] == 0
    assert link["request_crc_errors"] == 1 and link["reply_crc_errors"] == 1
    assert result["status"]["frame_errors"] == 1 and result["status"]["samples"] == 200
    assert result["run_status"] == "ok"


# Mutants of the 6-joint design: hand edits of its exported Verilog, each of which its
# proof must refuse (the unedited design is proven first).
# (MyHDL's instance prefixes depend on the conversions before it in the process: the
# mutants match the lines by pattern)
SIX_MUTANTS = {
    # the sequencer wraps after the fifth pass: the sixth joint never runs, no valid
    "a pass short": (r"(sequencer0\w*_jid\}\) == )\(6 - 1\)(\)\) begin)", r"\1(6 - 2)\2",
                     "latency"),
    "endless clear": (r"(\n            clearing <= )0;", r"\g<1>1;", "liveness"),
}


@pytest.mark.slow  # MyHDL conversion and Yosys' induction on the 6-joint design: ~1 min each
@pytest.mark.yosys
@pytest.mark.parametrize("mutant", sorted(SIX_MUTANTS))
def test_the_six_joint_design_is_proven_and_its_mutants_are_not(tmp_path, mutant):
    from hdl_gen.checks import proof
    from hdl_gen.rtl.convert import Design, convert
    from hdl_gen.rtl.top import ENTITY, output_names

    spec = six()
    report = convert(Design.from_scenario(load(SIX)), tmp_path, "Verilog")
    args = (ENTITY, report["probes"], report["latency_cycles"], output_names(spec))
    assert report["latency_cycles"] == 132
    clean = proof.prove(tmp_path, *args)
    assert clean.ran and clean.proven, clean
    assert set(clean.properties) == set(proof.PROPERTIES)
    assert sum("gain_register" in a for a in clean.assertions["gains"]) == 5 * 6
    before, after, broken = SIX_MUTANTS[mutant]
    source = (tmp_path / f"{ENTITY}.v").read_text()
    mutated, count = re.subn(before, after, source)
    assert count == 1, f"the mutant's line is not in the export once: {before}"
    (tmp_path / f"{ENTITY}.v").write_text(mutated)
    result = proof.prove(tmp_path, *args)
    assert result.ran and not result.proven, result
    if result.failed_step is not None:
        assert broken in result.properties, result
