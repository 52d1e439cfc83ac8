"""The exported HDL is the same bytes from every process: Python's hash randomisation
once reordered MyHDL's sensitivity lists from one export to the next."""

from __future__ import annotations

import os
import subprocess
import sys

from .conftest import ROOT


def _export(tmp_path, seed: str) -> dict[str, str]:
    out = tmp_path / f"seed{seed}"
    env = {**os.environ, "PYTHONHASHSEED": seed}
    subprocess.run([sys.executable, "-m", "pumactl", "export-vhdl", "configs/fpga_smc.yaml",
                    "--out", str(out), "--no-synth", "--no-check", "--vectors", "5"],
                   cwd=ROOT, env=env, check=True, capture_output=True, timeout=300)
    # MyHDL stamps each file with its path and the time: the rest must be equal
    return {name: "".join(line for line in (out / name).read_text().splitlines(True)
                          if "File:" not in line and "Date:" not in line)
            for name in ("pumactl_controller.v", "pumactl_controller.vhd")}


def test_two_processes_with_other_hash_seeds_export_the_same_hdl(tmp_path):
    a, b = _export(tmp_path, "1"), _export(tmp_path, "2")
    assert a == b
    assert "always @(" in a["pumactl_controller.v"]  # there are sensitivity lists to order
