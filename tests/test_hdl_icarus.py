"""The Verilog that is synthesised and flashed is simulated: Icarus runs the exported
Verilog on the export's vectors, bit-exact with the integer model, and a drift between
the two HDLs (or a broken Icarus) fails the export."""

from __future__ import annotations

import json
import shutil

import pytest

from hdl_gen.checks import icarus

pytestmark = pytest.mark.skipif(shutil.which("iverilog") is None,
                                reason="Icarus Verilog is not installed (apt-get install "
                                "-y iverilog)")


def test_the_export_checks_the_verilog_in_icarus_bit_exact(cli, tmp_path):
    out = tmp_path / "e"
    res = cli("export-vhdl", "configs/fpga_smc.yaml", "--out", out, "--no-synth",
              "--vectors", "300")
    assert res.returncode == 0, res.stderr
    assert "Icarus: 300 vectors, bit-exact with the integer model" in res.stdout
    checks = json.loads((out / "manifest.json").read_text())["checks"]
    assert checks["icarus"]["passed"] and checks["icarus"]["latency"] == [5, 5]
    assert checks["icarus"]["initiation_interval"] == [6, 6]
    assert (out / "tb_pumactl_controller.v").is_file()


def test_a_verilog_that_drifts_from_the_model_is_caught(cli, tmp_path):
    out = tmp_path / "e"
    assert cli("export-vhdl", "configs/fpga_smc.yaml", "--out", out, "--no-synth",
               "--vectors", "50", "--no-check").returncode == 0
    lines = (out / "vectors.txt").read_text().splitlines()
    words = lines[7].split()
    words[-2] = str(int(words[-2]) + 1)   # the model says one LSB more on tau_1
    lines[7] = " ".join(words)
    (out / "vectors.txt").write_text("\n".join(lines) + "\n")
    result = icarus.run_testbench(out, "pumactl_controller", ["pumactl_controller.v"],
                                  "tb_pumactl_controller.v")
    assert result.ran and result.vectors == 50 and result.mismatches == 1
    assert not result.passed and "vector 7 tau_1: got" in result.log


def test_an_icarus_that_fails_is_exit_3_with_its_words(cli, tmp_path, monkeypatch):
    fake = tmp_path / "iverilog"
    fake.write_text('#!/bin/sh\nif [ "$1" = -V ]; then echo "Icarus Verilog version 11.0"; '
                    'exit 0; fi\necho "tb.v:3: syntax error in the stand-in" >&2; exit 2\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PUMACTL_IVERILOG", str(fake))
    from hdl_gen.toolchain import tools

    tools.find.cache_clear()
    try:
        res = cli("export-vhdl", "configs/fpga_smc.yaml", "--out", tmp_path / "e",
                  "--no-synth", "--vectors", "4")
    finally:
        tools.find.cache_clear()
    assert res.returncode == 3
    assert "Icarus was found but the check failed" in res.stderr
    assert "syntax error in the stand-in" in res.stderr


@pytest.mark.slow  # the serial default design, 2,000 vectors: about 20 s in Icarus
def test_the_default_designs_verilog_is_bit_exact_in_icarus(cli, tmp_path):
    out = tmp_path / "e"
    res = cli("export-vhdl", "--out", out, "--no-synth", "--vectors", "2000")
    assert res.returncode == 0, res.stderr
    assert "Icarus: 2000 vectors, bit-exact with the integer model" in res.stdout
    assert "GHDL: 2000 vectors, bit-exact with the integer model" in res.stdout


@pytest.mark.slow  # a synthesis for the ECP5 and two gate-level runs
@pytest.mark.yosys
def test_the_routed_netlist_is_bit_exact_and_a_changed_lut_is_caught(cli, tmp_path):
    """The SMC-only design's routed ECP5 netlist, all 2,000 vectors, in the export; the
    same netlist with one LUT's truth table changed mismatches."""
    import re

    from hdl_gen.checks import gatelevel
    from hdl_gen.design.fixed import from_scenario
    from pumactl.spec import load

    out = tmp_path / "e"
    res = cli("export-vhdl", "configs/fpga_smc.yaml", "--out", out, "--no-check")
    assert res.returncode == 0, res.stderr[-2000:]
    assert "gate level (the routed netlist in Icarus): 2000 of 2000 vectors, bit-exact" \
        in res.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["gatelevel"]["passed"] and report["gatelevel"]["latency"] == [5, 5]
    assert "Routed netlist, simulated" in (out / "report.md").read_text()
    netlist = out / "gate-lfe5u-85f.v"
    text = netlist.read_text()
    inits = list(re.finditer(r"\.INIT\(16'h([0-9a-f]{4})\)", text))
    assert len(inits) > 100
    # change the truth table of LUTs a third of the way in, until one changes a torque
    manifest = json.loads((out / "manifest.json").read_text())
    spec = from_scenario(load(out / "config.resolved.yaml"))
    for m in inits[len(inits) // 3:len(inits) // 3 + 20]:
        flipped = f".INIT(16'h{int(m.group(1), 16) ^ 0xFFFF:04x})"
        netlist.write_text(text[:m.start()] + flipped + text[m.end():])
        g = gatelevel.check(out, "pumactl_controller", spec, manifest["latency_cycles"],
                            manifest["initiation_interval_cycles"], netlist.name,
                            progress=lambda s: None)
        if g["ran"] and not g["passed"]:
            break
    else:
        pytest.fail("no changed LUT among 20 changed a torque")
    assert g["mismatches"] > 0
