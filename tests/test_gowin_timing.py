"""Whether nextpnr's timing model of a family times paths through the multipliers, held to
the truth on a test design: registers, an XOR, an 18 x 18 multiplier, an adder, a
register. ``Family.times_multipliers`` decides whether a bitstream's Fmax is claimed; if
a newer nextpnr starts timing Gowin's multipliers, the Gowin case fails here, and the
claim can be made."""

from __future__ import annotations

import json

import pytest

from hdl_gen.catalog import boards
from hdl_gen.toolchain import tools

pytestmark = [pytest.mark.yosys, pytest.mark.slow]

DESIGN = """
module mt(input clk, output reg out);
  reg [17:0] a = 18'h1, b = 18'h2ACE1; reg [35:0] c = 0, y = 0;
  always @(posedge clk) begin
    a <= {a[16:0], a[17] ^ a[10]};  b <= {b[16:0], b[17] ^ b[12]};  c <= {c[34:0], y[35]};
    y <= ((a ^ b) * b) + c;
    out <= ^y;
  end
endmodule
"""


def _route(tmp_path, family: str) -> tuple[dict, set[str]]:
    """Synthesise and route the test design; its timing report and its multiplier cells."""
    fam = boards.FAMILIES[family]
    board = next(b for b in boards.BOARDS.values() if b.family == family)
    (tmp_path / "mt.v").write_text(DESIGN)
    yosys, pnr = tools.find("yosys"), tools.find(fam.pnr_tool)
    if not (yosys.found and pnr.found):
        pytest.skip(f"{yosys.reason or pnr.reason}")
    tools.check(tools.run("yosys", [*yosys.command, "-q", "-p", f"read_verilog mt.v; "
                                    f"{fam.synth} -top mt -json mt.json"], tmp_path),
                fam.synth)
    clk, out = board.sites["clk"], board.sites["led[0]"]
    if family == "ECP5":
        (tmp_path / "mt.lpf").write_text(f'LOCATE COMP "clk" SITE "{clk}";\n'
                                         f'LOCATE COMP "out" SITE "{out}";\n')
        placed = ["--lpf", "mt.lpf"]
    else:
        (tmp_path / "mt.cst").write_text(f'IO_LOC "clk" {clk};\nIO_LOC "out" {out};\n')
        placed = ["--vopt", "cst=mt.cst"]
    cmd = [*pnr.command, *board.pnr_args, "--json", "mt.json", *placed, "--freq", "25",
           "--report", "report.json", "--write", "routed.json", "--quiet"]
    tools.check(tools.run(fam.pnr_tool, cmd, tmp_path), fam.pnr_tool)
    routed = json.loads((tmp_path / "routed.json").read_text())
    cells = next(iter(routed["modules"].values()))["cells"]
    mults = {name for name, c in cells.items() if c["type"].startswith("MULT18X18")}
    return json.loads((tmp_path / "report.json").read_text()), mults


def _timed_cells(report: dict) -> set[str]:
    return {step[end]["cell"] for path in report.get("critical_paths", [])
            for step in path["path"] for end in ("from", "to") if end in step}


@pytest.mark.parametrize("family", sorted(boards.FAMILIES))
def test_the_family_flag_says_whether_the_multiplier_is_timed(tmp_path, family):
    report, mults = _route(tmp_path, family)
    assert mults, "the test design must use a hardware multiplier"
    through = bool(_timed_cells(report) & mults)
    assert through == boards.FAMILIES[family].times_multipliers, (
        f"{family}: the critical path {'runs' if through else 'does not run'} through a "
        f"multiplier, but times_multipliers={boards.FAMILIES[family].times_multipliers}; "
        f"Fmax {report['fmax']}")
