"""The board top (UART, frame decoder, register map) and the host side of `pumactl hil`."""

from __future__ import annotations

import os
import tty

import numpy as np
import pytest
from myhdl import Signal, StopSimulation, block, delay, instance, intbv

from hdl_gen.bittrue.model import IntegerDatapath
from hdl_gen.design import regmap
from hdl_gen.design.datapath import INPUTS
from hdl_gen.design.fixed import from_scenario
from hdl_gen.rtl import board_top as board
from pumactl.spec import load
from tests.conftest import CONFIGS, ROOT, require_ghdl

FPGA = CONFIGS / "fpga.yaml"
SMC = ["controller.estimators=[]"]   # the SMC-only core elaborates in a second


def test_the_committed_register_page_is_generated_from_the_map():
    scenario = load(FPGA)
    page = regmap.markdown(from_scenario(scenario), scenario.hdl.gains)
    assert (ROOT / "docs" / "fpga-registers.md").read_text() == page, \
        "regenerate it: python -m hdl_gen.design.regmap > docs/fpga-registers.md"


def test_crc8_is_the_standard_crc8_and_frames_carry_it():
    assert regmap.crc8(b"123456789") == 0xF4   # the CRC-8 (poly 0x07) check value
    f = regmap.frame(regmap.SYNC_REQUEST, regmap.SAMPLE, 7, 0, [-1, 5])
    assert f[0] == regmap.SYNC_REQUEST and f[4] == 2 and regmap.crc8(f[1:-1]) == f[-1]
    assert regmap.word_value(f[5:8]) == -1 and regmap.word_value(f[8:11]) == 5


def _uart_exchange(spec, options, requests, divisor=4):
    """Run the board top in MyHDL; send each request (bytes), collect the reply bytes."""
    clk, button = Signal(bool(0)), Signal(bool(1))
    rx, tx, led = Signal(bool(1)), Signal(bool(1)), Signal(intbv(0)[board.LEDS:])
    replies: list[int] = []

    @block
    def bench():
        dut = board.board_top(clk, button, rx, tx, led, spec=spec, divisor=divisor,
                              heartbeat_bits=8, core_options=options)

        @instance
        def clock():
            while True:
                yield delay(5)
                clk.next = not clk

        @instance
        def host():
            for _ in range(100):
                yield clk.posedge
            for request in requests:
                for byte in request:
                    for level in [0, *((byte >> k) & 1 for k in range(8)), 1]:
                        rx.next = level
                        for _ in range(divisor):
                            yield clk.posedge
                for _ in range(60 * 10 * divisor):   # the reply, and the sample before it
                    yield clk.posedge
            raise StopSimulation

        @instance
        def device():
            while True:
                yield tx.negedge
                for _ in range(divisor // 2):
                    yield clk.posedge
                byte = 0
                for k in range(8):
                    for _ in range(divisor):
                        yield clk.posedge
                    byte |= int(tx) << k
                for _ in range(divisor):
                    yield clk.posedge
                replies.append(byte)

        return dut, clock, host, device

    bench().run_sim()
    return bytes(replies)


def _split(replies: bytes) -> list[tuple[int, int, list[int]]]:
    """(cmd, seq, words) of each reply frame, its CRC checked."""
    frames, k = [], 0
    while k < len(replies):
        assert replies[k] == regmap.SYNC_REPLY
        cmd, seq, _addr, count = replies[k + 1:k + 5]
        end = k + 5 + 3 * count
        assert regmap.crc8(replies[k + 1:end]) == replies[end]
        frames.append((cmd, seq, [regmap.word_value(replies[i:i + 3])
                                  for i in range(k + 5, end, 3)]))
        k = end + 1
    return frames


def test_the_board_top_samples_as_the_model_and_a_corrupted_or_repeated_frame_runs_nothing():
    scenario = load(FPGA, SMC)
    spec = from_scenario(scenario)
    options = {"architecture": "serial", "pipeline": "multipliers", "gains": "runtime",
               "multipliers": 8}
    rng = np.random.default_rng(3)
    codes = {name: rng.integers(-2000, 2000, (1, 3)) for name in INPUTS}
    words = [int(codes[name][0, j]) for name in INPUTS for j in range(3)]
    good = regmap.frame(regmap.SYNC_REQUEST, regmap.SAMPLE, 1, regmap.INPUT_BASE, words)
    corrupted = bytearray(good)
    corrupted[20] ^= 0x10
    ident = regmap.frame(regmap.SYNC_REQUEST, regmap.READ, 0, regmap.OUTPUT_BASE, count=5)
    # new lambda codes through the gain registers, at the map's addresses
    lam = {r.name: r.address for r in regmap.register_map(spec)}
    lambdas = [int(c) * 2 for c in spec.gains["lambda"]]
    gains = regmap.frame(regmap.SYNC_REQUEST, regmap.WRITE, 2, lam["lambda_0"], lambdas)
    after = regmap.frame(regmap.SYNC_REQUEST, regmap.SAMPLE, 3, regmap.INPUT_BASE, words)
    frames = _split(_uart_exchange(spec, options, [ident, bytes(corrupted), good, good,
                                                   gains, after]))
    assert [f[0] for f in frames] == [regmap.READ, regmap.ERR_CRC, regmap.SAMPLE,
                                      regmap.SAMPLE, regmap.WRITE, regmap.SAMPLE]
    assert frames[0][2][-1] == regmap.IDENT
    model = IntegerDatapath(spec, 1)
    expected = model.sample(codes)["tau"][0]
    assert frames[2][2][:3] == expected.tolist()
    status = regmap.status_fields(frames[2][2][3] & 0xFFFFFF)
    assert status == {"samples": 1, "frame_errors": 1, "tau_saturations": 0}
    # the same seq again (a host retry after a lost reply): answered, not run again
    assert frames[3][2] == frames[2][2]
    model.gains["lambda"] = np.array(lambdas, dtype=np.int64)
    assert frames[5][2][:3] == model.sample(codes)["tau"][0].tolist()
    assert frames[5][2][:3] != frames[2][2][:3]


def test_hil_against_a_silent_port_stops_in_one_line_and_writes_nothing(cli, tmp_path):
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        res = cli("hil", "--port", os.ttyname(slave), "--timeout", "0.05", "--retries", "1",
                  "--out", tmp_path / "runs")
    finally:
        os.close(master)
        os.close(slave)
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "no valid reply from the board" in lines[0]
    assert "nothing was written" in lines[0] and "Traceback" not in res.stderr
    assert not any((tmp_path / "runs").iterdir())


def test_hil_against_a_port_that_answers_garbage_stops_in_one_line(cli, tmp_path):
    """Random bytes (reply syncs among them) for every request: never a valid reply."""
    import threading

    master, slave = os.openpty()
    tty.setraw(slave)
    stop = threading.Event()

    def babble():
        rng = np.random.default_rng(0)
        while not stop.is_set():
            noise = rng.integers(0, 256, 64, dtype=np.uint8)
            noise[::7] = regmap.SYNC_REPLY
            os.write(master, noise.tobytes())
            stop.wait(0.005)

    thread = threading.Thread(target=babble, daemon=True)
    thread.start()
    try:
        res = cli("hil", "--port", os.ttyname(slave), "--timeout", "0.1", "--retries", "2",
                  "--out", tmp_path / "runs")
    finally:
        stop.set()
        thread.join()
        os.close(master)
        os.close(slave)
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "no valid reply from the board" in lines[0], lines
    assert "nothing was written" in lines[0] and not any((tmp_path / "runs").iterdir())


def test_the_host_takes_its_addresses_from_the_map():
    from hdl_gen.host import hil

    regs = {r.name: r for r in regmap.register_map(from_scenario(load(FPGA)))}
    assert [regs[f"{n}_{j}"].address for n in INPUTS for j in range(3)] == \
        list(range(regmap.INPUT_BASE, regmap.INPUT_BASE + 15))
    assert [regs[n].address for n in regmap.OUTPUT_BLOCK] == \
        list(range(regmap.OUTPUT_BASE, regmap.OUTPUT_BASE + len(regmap.OUTPUT_BLOCK)))

    class Model:  # what BoardController reads of a FixedPointController
        spec, rate, tuner = from_scenario(load(FPGA)), 1000.0, None

    board_controller = hil.BoardController(Model(), link=None)
    assert board_controller._lambda_addr == regs["lambda_0"].address


def test_hil_with_a_port_that_does_not_exist_is_one_line(cli, tmp_path):
    res = cli("hil", "--port", str(tmp_path / "ttyNONE"), "--out", tmp_path / "runs")
    assert res.returncode == 2
    assert "--port" in res.stderr and "cannot open it" in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.slow
@pytest.mark.ghdl
def test_the_board_top_closes_the_loop_through_its_uart_for_200_periods(tmp_path):
    """GHDL runs the board top's VHDL; `pumactl hil`'s own host code drives it over a pty,
    lambda tuned online (written through the gain registers); one request byte and one
    reply byte are corrupted on the wire and retried."""
    require_ghdl()
    from hdl_gen.checks.board_cosim import run_board_cosim

    # request byte 100: a data byte of the second SAMPLE (after the 6-byte READ of the
    # id); reply byte 300: a data byte of a later SAMPLE's reply (18 bytes each)
    result = run_board_cosim(FPGA, ["controller.tuning.enabled=true"], 200,
                             tmp_path / "board", corrupt_request_byte=100,
                             corrupt_reply_byte=300)
    assert result["periods"] == 200 and result["identical_to_model_closed_loop"]
    assert result["corrupted"] == {"request": True, "reply": True}
    link = result["link"]
    assert link["frames"] > 201   # the id, 200 samples, and lambda writes between them
    assert link["request_crc_errors"] == 1 and link["reply_crc_errors"] == 1
    assert link["retries"] == 2 and link["timeouts"] == 0
    assert result["status"]["frame_errors"] == 1
    assert result["status"]["samples"] == 200 % 256   # no period was run twice
    assert result["run_status"] == "ok"


@pytest.mark.slow
@pytest.mark.ghdl
def test_the_held_input_smc_core_closes_the_loop_in_the_board_top(tmp_path):
    """configs/fpga_smc.yaml (no input registers: the board's register file holds the
    inputs for the sample) through the UART, bit-identical to the integer model's loop."""
    require_ghdl()
    from hdl_gen.checks.board_cosim import run_board_cosim

    result = run_board_cosim(CONFIGS / "fpga_smc.yaml", ["sim.duration=0.06"], 60,
                             tmp_path / "board")
    assert result["periods"] == 60 and result["identical_to_model_closed_loop"]
    assert result["status"] == {"samples": 60, "frame_errors": 0, "tau_saturations": 0}
    assert result["link"]["retries"] == 0 and result["run_status"] == "ok"


@pytest.mark.slow
@pytest.mark.yosys
def test_export_for_a_board_writes_a_bitstream_that_round_trips(cli, tmp_path):
    """export-vhdl --board: the board top routed at the board's clock and packed; the
    bitstream unpacks (ecpunpack) to a configuration that packs to the same bits. (The
    SMC-only core keeps it short; docs/fpga.md gives the default design's figures.)"""
    import json
    import shutil
    import subprocess

    folder = tmp_path / "export"
    res = cli("export-vhdl", "--out", folder, "--no-check", "--no-synth", "--vectors", "5",
              "--set", SMC[0], "--board", "ulx3s-85f")
    assert res.returncode == 0, res.stderr
    figures = json.loads((folder / "bitstream.json").read_text())
    assert figures["met"] and figures["fmax_mhz"] >= 25.0 and figures["clock_mhz"] == 25.0
    assert figures["flash"] == "openFPGALoader -b ulx3s ulx3s-85f.bit"
    # routed over the core's 5 placer seeds; the seed with the most slack is packed
    assert [s["seed"] for s in figures["seeds"]] == [1, 2, 3, 4, 5]
    lo, mid, hi = figures["fmax_min_median_max_mhz"]
    assert lo <= mid <= hi and figures["fmax_mhz"] == hi
    assert "met on 5 of 5 seeds" in res.stdout and f"seed {figures['seed']} packed" in res.stdout
    bit = folder / "ulx3s-85f.bit"
    assert bit.stat().st_size > 100_000 and (folder / "ulx3s-85f.svf").is_file()
    unpack, pack = shutil.which("yowasp-ecpunpack"), shutil.which("yowasp-ecppack")
    assert unpack and pack
    # YoWASP tools see the folder they run in: relative names
    subprocess.run([unpack, bit.name, "unpacked.config"], cwd=folder, check=True,
                   capture_output=True)
    text = (folder / "unpacked.config").read_text()
    assert ".device LFE5U-85F" in text
    subprocess.run([pack, "--input", "unpacked.config", "--bit", "again.bit"], cwd=folder,
                   check=True, capture_output=True)
    assert (folder / "again.bit").read_bytes() == bit.read_bytes()
    assert "bitstream for the Radiona ULX3S" in res.stdout
    assert "## Board bitstream (measured)" in (folder / "report.md").read_text()


@pytest.mark.slow
@pytest.mark.yosys
def test_a_gowin_board_gets_its_bitstream_from_another_family_flow(cli, tmp_path):
    """A second family, another packer and placer: the SMC datapath of
    configs/fpga_smc.yaml in the board top on the Tang Primer 20K's GW2A, routed at its
    27 MHz (nextpnr-himbaechel) and packed (gowin_pack); Apicula's unpacker reads the
    bitstream back as a netlist with the board top's outputs."""
    import json
    import re
    import shutil
    import subprocess

    folder = tmp_path / "export"
    res = cli("export-vhdl", CONFIGS / "fpga_smc.yaml", "--out", folder, "--no-check",
              "--no-synth", "--vectors", "5", "--board", "tang-primer-20k")
    assert res.returncode == 0, res.stderr
    figures = json.loads((folder / "bitstream.json").read_text())
    assert figures["family"] == "GW2A" and figures["part"] == "GW2A-LV18PG256C8/I7"
    assert figures["met"] and figures["fmax_mhz"] >= 27.0 and figures["divisor"] == 27
    assert figures["resources"]["multipliers (MULT18X18)"]["used"] > 0
    assert figures["flash"] == "openFPGALoader -b tangprimer20k tang-primer-20k.fs"
    assert 'IO_LOC "button" T10;' in (folder / "tang-primer-20k.cst").read_text()
    # T10 is SSPI's SI: freed as a user pin for the router and the packer
    assert any("--vopt sspi_as_gpio" in c for c in figures["commands"])
    assert any("--sspi_as_gpio" in c and "gowin_pack" in c for c in figures["commands"])
    # the Gowin timing model does not cover the multipliers: no Fmax claimed
    assert figures["timing_claimed"] is False
    assert "no Fmax and no timing closure are claimed" in res.stdout
    line = res.stdout.split("bitstream for the Sipeed")[1].split("\n")[0]
    assert not re.search(r"Fmax \d", line) and "met" not in line.split(";")[1], line
    unpack = shutil.which("gowin_unpack")
    assert unpack
    subprocess.run([unpack, "-d", "GW2A-18", "-o", "unpacked.v", "tang-primer-20k.fs"],
                   cwd=folder, check=True, capture_output=True, timeout=600)
    netlist = (folder / "unpacked.v").read_text()
    cells = re.findall(r"^\s*([A-Z][A-Z0-9_]*) \S+ \(", netlist, re.M)
    assert cells.count("OBUF") >= 5  # uart_out and the four LEDs
    assert cells.count("LUT4") > 500
    assert "bitstream for the Sipeed Tang Primer 20K" in res.stdout


def test_an_unknown_board_is_refused_before_anything_is_written(cli, tmp_path):
    res = cli("export-vhdl", "--out", tmp_path / "x", "--board", "nope")
    assert res.returncode == 2 and "--board 'nope': not a known board" in res.stderr
    assert "ulx3s-85f" in res.stderr and not (tmp_path / "x").exists()


@pytest.mark.slow  # `pumactl run` in fixed point compiles its loop (cached after)
def test_hil_writes_the_run_folder_of_pumactl_run_with_the_boards_torques(cli, tmp_path):
    """Against a board emulated by the integer model over a pty: the same run folder and
    torques as `pumactl run ... arithmetic=fixed`, plus hil.json."""
    import csv
    import json

    from tests.board_emulator import BoardEmulator

    short = ["--set", "sim.duration=0.05", "--no-plots"]
    spec = from_scenario(load(FPGA, ["controller.arithmetic=fixed"]))
    with BoardEmulator(spec) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", *short)
    assert res.returncode == 0, res.stderr
    ref = cli("run", FPGA, "--out", tmp_path / "run", "--set", "controller.arithmetic=fixed",
              *short)
    assert ref.returncode == 0, ref.stderr
    (hil_run,), (ref_run,) = (tmp_path / "hil").iterdir(), (tmp_path / "run").iterdir()
    assert {p.name for p in ref_run.iterdir()} <= {p.name for p in hil_run.iterdir()}

    def torques(folder):
        with open(folder / "timeseries.csv") as fh:
            rows = list(csv.DictReader(fh))
        return [[row[k] for k in row if k.startswith("tau")] for row in rows]

    assert torques(hil_run) == torques(ref_run) and len(torques(ref_run)) == 51
    stats = json.loads((hil_run / "hil.json").read_text())
    assert stats["frames"] == 52 and stats["retries"] == 0   # the id, then 51 samples
    assert board.samples == 51
    assert "frames 52, retries 0" in res.stdout


def test_hil_stops_cleanly_when_the_board_is_lost_mid_run(cli, tmp_path):
    from tests.board_emulator import BoardEmulator

    spec = from_scenario(load(FPGA, ["controller.arithmetic=fixed"]))
    with BoardEmulator(spec, stop_after=10) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", "--timeout", "0.1",
                  "--retries", "1", "--set", "sim.duration=0.05", "--no-plots")
    assert res.returncode == 2, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "no valid reply from the board to SAMPLE" in lines[0], lines
    assert "nothing was written" in lines[0] and not any((tmp_path / "hil").iterdir())
