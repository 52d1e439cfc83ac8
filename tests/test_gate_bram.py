"""The gate-level DP16KD model (hdl_gen/checks/gatelevel.py): a one-read, one-write
memory as the consequent RAMs are written, synthesised by Yosys for the ECP5 (it maps to
DP16KD block RAM), simulated in Icarus with the models against the memory's own RTL
over random writes and reads; the same netlist with two read-address pins swapped is
caught. (Yosys' own cells_sim.v gives a DP16KD without behaviour: every read x.)"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from hdl_gen.checks import gatelevel
from hdl_gen.toolchain import tools

pytestmark = [pytest.mark.yosys]

RAM = """
module ram (input clk, input we, input [7:0] wa, input [7:0] ra, input [17:0] wd,
            output reg [17:0] rd);
  reg [17:0] cells [0:149];
  always @(posedge clk) begin
    if (we) cells[wa] <= wd;
    rd <= cells[ra];
  end
endmodule
"""

BENCH = """
`timescale 1ns/1ps
module tb;
  reg clk = 0, we = 0;
  reg [7:0] wa = 0, ra = 0;
  reg [17:0] wd = 0;
  wire [17:0] rd;
  reg [17:0] model [0:149];
  reg [17:0] want;
  integer k, errors, reads;
  ram dut (.clk(clk), .we(we), .wa(wa), .ra(ra), .wd(wd), .rd(rd));
  always #5 clk = !clk;
  initial begin
    errors = 0; reads = 0;
    for (k = 0; k < 150; k = k + 1) begin   // every word written first, as the sweep does
      @(negedge clk); we = 1; wa = k; wd = k * 7; model[k] = k * 7;
    end
    for (k = 0; k < 3000; k = k + 1) begin
      @(negedge clk);
      we = ($random & 1); wa = ($unsigned($random) % 150); wd = $random;
      ra = ($unsigned($random) % 150);
      if (we && ra == wa) ra = (ra + 1) % 150;   // no read of the word written this edge
      want = model[ra];
      if (we) model[wa] = wd;
      @(posedge clk); #1;
      reads = reads + 1;
      if (rd !== want) errors = errors + 1;
    end
    $display("BRAM reads=%0d errors=%0d", reads, errors);
    $finish;
  end
endmodule
"""


def _run(folder, netlist_text: str) -> tuple[int, int]:
    (folder / "gate.v").write_text(netlist_text)
    (folder / "tb.v").write_text(BENCH)
    sources = gatelevel.models(folder)
    iverilog = tools.find("iverilog").command[0]
    vvp = shutil.which("vvp", path=str(Path(iverilog).parent)) or shutil.which("vvp")
    build = subprocess.run([iverilog, "-g2012", "-I", gatelevel.MODELS_DIR, "-o", "sim",
                            "tb.v", "gate.v", *sources], cwd=folder, capture_output=True,
                           text=True)
    assert build.returncode == 0, build.stderr[-2000:]
    run = subprocess.run([vvp, "sim"], cwd=folder, capture_output=True, text=True,
                         timeout=300)
    m = re.search(r"BRAM reads=(\d+) errors=(\d+)", run.stdout)
    assert m, run.stdout[-2000:]
    return int(m.group(1)), int(m.group(2))


def test_the_dp16kd_model_reads_what_was_written_and_a_swapped_address_is_caught(tmp_path):
    yosys = tools.find("yosys")
    if not yosys.found or not tools.find("iverilog").found:
        pytest.skip("needs Yosys and Icarus")
    if gatelevel.models(tmp_path) is None:
        pytest.skip("the installed Yosys has no ECP5 cell library")
    (tmp_path / "ram.v").write_text(RAM)
    synth = subprocess.run([*yosys.command, "-q", "-p", "read_verilog ram.v; synth_ecp5 -top "
                            "ram; write_verilog -noattr gate.v"], cwd=tmp_path,
                           capture_output=True, text=True)
    assert synth.returncode == 0, synth.stderr[-2000:]
    netlist = (tmp_path / "gate.v").read_text()
    assert "DP16KD" in netlist   # the memory is block RAM, the case the model is for
    assert _run(tmp_path, netlist) == (3000, 0)
    # two read-address pins swapped: the model reads other words
    a4, a5 = (re.search(rf"\.ADB{k}\(([^)]*)\)", netlist).group(1) for k in (4, 5))
    swapped = re.sub(r"\.ADB4\([^)]*\)", f".ADB4({a5})", netlist, count=1)
    swapped = re.sub(r"\.ADB5\([^)]*\)", f".ADB5({a4})", swapped, count=1)
    reads, errors = _run(tmp_path, swapped)
    assert reads == 3000 and errors > 1000
