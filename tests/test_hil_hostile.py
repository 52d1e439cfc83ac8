"""``pumactl hil`` cannot be fooled: against the board emulator, a board flashed with
another design, a port another process holds, another host driving the board, a
diverged run, torque words wider than their format, malformed and stale replies, and a
run over the memory bound. Each is refused in one line (or retried), never a traceback,
never a wrong ``status: ok``."""

from __future__ import annotations

import json

import pytest

from hdl_gen.design import regmap as rm
from hdl_gen.design.fixed import from_scenario
from pumactl.spec import load
from tests.board_emulator import BoardEmulator

from .conftest import CONFIGS

FPGA = CONFIGS / "fpga.yaml"
SHORT = ["--set", "sim.duration=0.02", "--no-plots"]


@pytest.fixture(scope="module")
def spec():
    return from_scenario(load(FPGA, ["controller.arithmetic=fixed"]))


def _one_line(res) -> str:
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    return lines[0]


def _nothing_written(folder) -> bool:
    return not folder.exists() or not any(folder.iterdir())


def test_a_board_flashed_with_another_design_is_refused_naming_both(cli, tmp_path):
    compact = from_scenario(load(CONFIGS / "fpga_compact.yaml",
                                 ["controller.arithmetic=fixed"]))
    with BoardEmulator(compact) as board:
        res = cli("hil", FPGA, "--port", board.port, "--out", tmp_path / "hil", *SHORT)
    assert res.returncode == 2
    line = _one_line(res)
    ours = rm.design_id(from_scenario(load(FPGA)))
    assert f"the board runs design 0x{rm.design_id(compact):06X}" in line
    assert "the shipped fpga_compact.yaml" in line and f"0x{ours:06X}" in line, line
    assert board.samples == 0 and _nothing_written(tmp_path / "hil")


def test_the_design_identity_follows_what_the_board_computes():
    base = from_scenario(load(FPGA))
    assert rm.design_id(from_scenario(load(FPGA, ["hdl.route.clock_mhz=40",
                                                  "sim.duration=2"]))) == rm.design_id(base)
    for change in ("controller.W=31", "hdl.word_length=20", "hdl.rounding=floor",
                   "controller.lambda=[3,6,7]"):
        assert rm.design_id(from_scenario(load(FPGA, [change]))) != rm.design_id(base), change


def test_a_port_another_process_holds_is_refused_and_untouched(cli, tmp_path, spec):
    import serial

    with BoardEmulator(spec) as board:
        holder = serial.Serial(board.port, exclusive=True)
        try:
            res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", *SHORT)
        finally:
            holder.close()
    assert res.returncode == 2
    assert "in use by another program" in _one_line(res)
    assert board.samples == 0 and _nothing_written(tmp_path / "hil")


def test_another_host_driving_the_board_is_seen_by_its_sample_counter(cli, tmp_path, spec):
    with BoardEmulator(spec, other_host=1) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", *SHORT)
    assert res.returncode == 2
    assert "sample counter went from" in _one_line(res)
    assert _nothing_written(tmp_path / "hil")


def test_a_diverged_run_is_exit_3_as_in_run(cli, tmp_path, spec):
    with BoardEmulator(spec) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", *SHORT,
                  "--set", "sim.max_abs_qd=0.5")
    assert res.returncode == 3, res.stderr
    assert "status: diverged" in res.stdout and "diverged at t =" in res.stderr
    (folder,) = (tmp_path / "hil").iterdir()
    assert json.loads((folder / "metrics.json").read_text())["status"] == "diverged"


def _rewrite_sample_reply(data: bytes, change) -> bytes:
    """A reply frame with its words changed by ``change(cmd, words)`` and a valid CRC."""
    cmd, seq, addr, count = data[1:5]
    words = [rm.word_value(data[5 + 3 * k:8 + 3 * k]) for k in range(count)]
    cmd, words = change(cmd, words)
    return rm.frame(rm.SYNC_REPLY, cmd, seq, addr, words)


def test_a_torque_wider_than_its_format_is_never_taken(cli, tmp_path, spec):
    def wide(data, n):
        if data[1] != rm.SAMPLE:
            return data
        return _rewrite_sample_reply(data, lambda c, w: (c, [0x7FFFFF, *w[1:]]))

    with BoardEmulator(spec, mutate=wide) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", "--timeout", "0.1",
                  "--retries", "1", *SHORT)
    assert res.returncode == 2
    line = _one_line(res)
    assert "malformed reply (torque 0 code 8388607 is outside its format" in line, line
    assert _nothing_written(tmp_path / "hil")


@pytest.mark.parametrize("change, said", [
    (lambda c, w: (rm.READ, w), "a reply of command READ to SAMPLE"),
    (lambda c, w: (c, w[:2]), "2 words where SAMPLE replies with 4"),
    (lambda c, w: (c, []), "0 words where SAMPLE replies with 4"),
])
def test_a_malformed_reply_with_a_valid_crc_is_retried_then_one_line(cli, tmp_path, spec,
                                                                     change, said):
    # the third reply (the second SAMPLE's) is malformed once: retried, and the run is whole
    def once(data, n):
        return _rewrite_sample_reply(data, change) if n == 2 else data

    with BoardEmulator(spec, mutate=once) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "ok", *SHORT)
    assert res.returncode == 0, res.stderr
    (folder,) = (tmp_path / "ok").iterdir()
    stats = json.loads((folder / "hil.json").read_text())
    assert stats["malformed_replies"] == 1 and stats["retries"] == 1
    assert stats["timeouts"] == 0

    def always(data, n):
        return _rewrite_sample_reply(data, change) if data[1] == rm.SAMPLE else data

    with BoardEmulator(spec, mutate=always) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "bad", "--timeout", "0.1",
                  "--retries", "2", *SHORT)
    assert res.returncode == 2 and said in _one_line(res)


def test_a_wrong_sequence_reply_is_counted_stale_not_a_timeout(cli, tmp_path, spec):
    def late(data, n):  # the second SAMPLE's reply carries the first one's seq
        if n != 2:
            return data
        return data[:2] + bytes([(data[2] - 1) & 0xFF]) + data[3:-1] + \
            bytes([rm.crc8(data[1:2] + bytes([(data[2] - 1) & 0xFF]) + data[3:-1])])

    with BoardEmulator(spec, mutate=late) as board:
        res = cli("hil", "--port", board.port, "--out", tmp_path / "hil", "--timeout", "0.1",
                  *SHORT)
    assert res.returncode == 0, res.stderr
    (folder,) = (tmp_path / "hil").iterdir()
    stats = json.loads((folder / "hil.json").read_text())
    assert stats["stale_replies"] == 1 and stats["timeouts"] == 0 and stats["retries"] == 1
    assert stats["period_ms"]["median"] is not None


def test_hil_applies_runs_memory_bound_before_the_port(cli, tmp_path):
    res = cli("hil", "--port", str(tmp_path / "no-such-port"), "--out", tmp_path / "hil",
              "--set", "sim.duration=1000000")
    assert res.returncode == 2
    line = _one_line(res)
    assert "sim.max_memory_mb" in line and "no-such-port" not in line, line


@pytest.mark.parametrize("args, said", [
    (["--timeout", "nan"], "nan is not a number of seconds"),
    (["--baud", "3000000000"], "--baud"),
])
def test_hils_numbers_are_checked_in_one_line(cli, tmp_path, args, said):
    res = cli("hil", "--port", "/dev/null", "--out", tmp_path / "hil", *args)
    assert res.returncode == 2 and said in _one_line(res)
