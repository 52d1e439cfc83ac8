"""`pumactl reproduce --quick`: every experiment runs and the report is assembled."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from .conftest import ROOT


@pytest.mark.slow  # four sweeps in subprocesses
def test_quick_reproduction(tmp_path):
    out = tmp_path / "rep"
    res = subprocess.run([sys.executable, "-m", "pumactl", "reproduce", "--quick", "--out",
                          str(out), "--executor", "serial"], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    text = (out / "REPRODUCTION.md").read_text()
    assert "QUICK FORM" in text
    for heading in ("## Table 3", "## Fig. 5", "## Fig. 7", "## Fig. 9"):
        assert heading in text
    # the paper's values stand next to ours
    assert "-5.17, 14.27, -1.142" in text and "paired over 3 noise seeds" in text
    with (out / "fig5.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["controller"] for r in rows} >= {"boundary_layer", "fuzzy_smc",
                                               "fuzzy_smc (model-free)", "smc"}
    assert len(list((out / "figures").glob("*.png"))) == 9
    # a second run into the same folder is refused, not merged
    again = subprocess.run([sys.executable, "-m", "pumactl", "reproduce", "--quick", "--out",
                            str(out)], cwd=ROOT, capture_output=True, text=True, check=False)
    assert again.returncode == 2 and "not empty" in again.stderr
