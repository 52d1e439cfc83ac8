"""The generated VHDL testbench judges every vector: torques (a metavalue is a mismatch),
latency and initiation interval. Run in GHDL against small stand-in designs with the
controller's ports, one correct and two wrong in ways the design could be."""

from __future__ import annotations

import pytest

from hdl_gen.checks import ghdl
from hdl_gen.design.datapath import INPUT_FORMATS, INPUTS
from hdl_gen.design.fixed import from_scenario
from pumactl.spec import load
from tests.conftest import CONFIGS, require_ghdl

pytestmark = [pytest.mark.ghdl, pytest.mark.slow]  # GHDL analyses and runs a testbench each
LAT = 5  # the stand-in's latency; its interval is LAT + 1, as the controller's handshake


def stand_in(spec, tau: str, late_on: int = 0) -> str:
    """VHDL of an entity with the controller's ports: ``valid`` LAT edges after the
    accepting one (LAT + 1 for sample number ``late_on``), torques ``tau``."""
    data = [f"{n}_{j}" for n in INPUTS for j in range(3)]
    width = {f"{n}_{j}": spec.formats[INPUT_FORMATS[n]].width for n in INPUTS for j in range(3)}
    tw, gw = spec.formats["tau"].width, spec.hdl.gain_word_length
    ports = ";\n".join(
        ["    clk, reset, start: in std_logic", "    ready, valid: out std_logic"]
        + [f"    {p}: in signed({width[p] - 1} downto 0)" for p in data]
        + [f"    tau_{j}: out signed({tw - 1} downto 0)" for j in range(3)]
        + ["    gain_we: in std_logic", "    gain_addr: in unsigned(4 downto 0)",
           f"    gain_data: in signed({gw - 1} downto 0)"])
    return f"""library ieee;
use ieee.std_logic_1164.all;
use ieee.numeric_std.all;
entity stand_in is
  port (
{ports}
  );
end entity;
architecture rtl of stand_in is
  signal busy: std_logic := '0';
  signal cnt, k: integer := 0;
begin
  ready <= not busy;
  tau_0 <= {tau}; tau_1 <= {tau}; tau_2 <= {tau};
  process (clk) is
    variable lat: integer;
  begin
    if rising_edge(clk) then
      valid <= '0';
      if reset = '1' then
        busy <= '0'; cnt <= 0; k <= 0;
      elsif busy = '0' and start = '1' then
        busy <= '1'; cnt <= 0; k <= k + 1;
      elsif busy = '1' then
        lat := {LAT};
        if k = {late_on} then lat := {LAT + 1}; end if;
        if cnt = lat - 1 then
          busy <= '0'; valid <= '1';
        else
          cnt <= cnt + 1;
        end if;
      end if;
    end if;
  end process;
end architecture;
"""


def run(tmp_path, tau: str, late_on: int = 0, vectors: int = 4) -> ghdl.GhdlResult:
    require_ghdl()
    spec = from_scenario(load(CONFIGS / "fpga.yaml"), "fpga.yaml")
    (tmp_path / "stand_in.vhd").write_text(stand_in(spec, tau, late_on))
    (tmp_path / "tb.vhd").write_text(ghdl.testbench_vhdl(spec, "stand_in", latency=LAT,
                                                         interval=LAT + 1))
    (tmp_path / "vectors.txt").write_text(("0 " * 15 + "0 0 0\n") * vectors)
    return ghdl.run_testbench(tmp_path, "stand_in", ["stand_in.vhd"], "tb.vhd")


def test_a_design_that_keeps_its_schedule_passes(tmp_path):
    r = run(tmp_path, "(others => '0')")
    assert r.ran and r.passed, r.log[-2000:]
    assert (r.vectors, r.mismatches, r.timing_errors) == (4, 0, 0)
    assert (r.latency, r.latency_max) == (LAT, LAT)
    assert (r.interval, r.interval_max) == (LAT + 1, LAT + 1)


def test_a_metavalue_torque_is_a_mismatch_not_a_zero(tmp_path):
    r = run(tmp_path, "(others => 'X')")
    assert r.ran and not r.passed
    assert r.mismatches == 3 * 4, r.log[-2000:]
    assert "a metavalue" in r.log


def test_a_late_sample_past_the_first_is_caught(tmp_path):
    r = run(tmp_path, "(others => '0')", late_on=3)
    assert r.ran and not r.passed and r.mismatches == 0
    assert (r.latency, r.latency_max) == (LAT, LAT + 1)
    assert r.interval_max == LAT + 2  # the sample after the late one waits for it
    assert r.timing_errors == 2, r.log[-2000:]
