"""pumactl export-vhdl and hdl-report from the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import CONFIGS, require_ghdl


@pytest.mark.slow  # MyHDL conversion and GHDL
@pytest.mark.ghdl
def test_export_vhdl_writes_the_folder(cli, tmp_path):
    out = tmp_path / "fpga"
    proc = cli("export-vhdl", str(CONFIGS / "fpga.yaml"), "--out", str(out),
                   "--set", "controller.estimators=[]", "--vectors", "50", "--no-synth")
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["formats"]["signals"]["tau"]["width"] == 18
    assert "multipliers" in proc.stdout and f"export folder: {out}" in proc.stdout
    assert (out / "report.md").exists() and not list(tmp_path.glob(".tmp-*"))
    again = cli("hdl-report", str(out), "--no-synth")
    assert again.returncode == 0, again.stderr


@pytest.mark.slow  # MyHDL conversion and GHDL
@pytest.mark.ghdl
def test_export_with_a_relative_out_is_checked_in_ghdl(cli, tmp_path):
    # The default config and a relative --out, from an unrelated folder: the GHDL check
    # runs inside the staged folder and must not lose its relative work directory.
    require_ghdl()
    proc = cli("export-vhdl", "--out", "rel/fpga", "--set", "controller.estimators=[]",
                   "--vectors", "50", "--no-synth", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "GHDL: 50 vectors, bit-exact" in proc.stdout, proc.stdout[-800:]
    assert (tmp_path / "rel" / "fpga" / "manifest.json").exists()


def test_bad_word_length_is_one_line_and_writes_nothing(cli, tmp_path):
    out = tmp_path / "fpga"
    proc = cli("export-vhdl", "--out", str(out), "--set", "hdl.word_length=8")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "hdl.word_length" in lines[0] and "needs" in lines[0]
    assert "Traceback" not in proc.stderr and not out.exists()


def test_hdl_report_on_a_non_export_folder(cli, tmp_path):
    proc = cli("hdl-report", str(tmp_path))
    assert proc.returncode == 2 and "not an export folder" in proc.stderr


def test_export_never_replaces_a_folder_with_content(cli, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("a user's file")
    proc = cli("export-vhdl", "--out", str(out), "--no-synth")
    assert proc.returncode == 2 and "not empty" in proc.stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_export_default_config_is_found_from_any_folder(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pumactl", "validate", "configs/fpga.yaml"],
                          cwd=tmp_path, capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and "FPGA datapath: ok" in proc.stdout, proc.stderr


@pytest.mark.parametrize(("args", "expect"), [
    (["--sweep", "nowhere.yaml"], "nowhere.yaml"),
    (["--set-not-an-option"], "No such option"),
    (["--margin", "0.5"], "--margin"),
    ([str(CONFIGS / "step.yaml")], "controller.type"),
])
def test_hdl_ranges_bad_input_is_one_line_and_writes_nothing(cli, tmp_path, args, expect):
    out = tmp_path / "r"
    proc = cli("hdl-ranges", *args, "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


@pytest.mark.slow  # 2 x 2 closed-loop runs in the integer model
def test_hdl_ranges_writes_its_proposal(cli, tmp_path):
    out = tmp_path / "r"
    proc = cli("hdl-ranges", "--samples", "2", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "hdl:\n  ranges:" in proc.stdout and f"hdl-ranges folder: {out}" in proc.stdout
    assert {p.name for p in out.iterdir()} == {"ranges.yaml", "ranges.md", "extremes.csv"}
