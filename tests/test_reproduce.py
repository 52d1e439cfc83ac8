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
    # Table 3 under both readings of A, and the tuned row from a fresh (CI-sized) search
    assert "A = 0: SS error (rad)" in text and "A = 30: SS error (rad)" in text
    assert "| tuned: lambda = (" in text and "tune/TUNE.md" in text
    assert (out / "tune" / "TUNE.md").exists() and (out / "tune" / "best.yaml").exists()
    with (out / "table3.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert [(r["gains"], float(r["A"])) for r in table[:6]] == [
        (g, a) for g in ("data1", "data2", "data3") for a in (0.0, 30.0)]
    assert [r["gains"] for r in table[6:]] == ["tuned", "tuned"]
    with (out / "fig5.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["controller"] for r in rows} >= {"boundary_layer", "fuzzy_smc",
                                               "fuzzy_smc (model-free)", "smc"}
    assert len(list((out / "figures").glob("*.png"))) == 9
    # a second run into the same folder is refused, not merged
    again = subprocess.run([sys.executable, "-m", "pumactl", "reproduce", "--quick", "--out",
                            str(out)], cwd=ROOT, capture_output=True, text=True, check=False)
    assert again.returncode == 2 and "not empty" in again.stderr


@pytest.mark.parametrize("name,fragment", [
    ("fuzzy_smc.yaml", "controller.type: Table 3's tuned row needs a boundary-layer SMC"),
    ("nothing.yaml", "no such file"),
])
def test_a_bad_tuned_row_is_one_line_and_writes_nothing(tmp_path, name, fragment):
    res = subprocess.run([sys.executable, "-m", "pumactl", "reproduce", "--quick", "--out",
                          str(tmp_path / "rep"), "--tuned", str(ROOT / "configs" / name)],
                         cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 2 and fragment in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "rep").exists()


def test_table3_rows_are_found_by_their_swept_values_not_their_place(tmp_path):
    """The rows of Table 3 come from the runs whose A, lambda, K and phi are the row's:
    the same records in any order of the sweep; a missing row is one line."""
    from types import SimpleNamespace

    from pumactl.app import reproduce as rep
    from pumactl.spec import PumactlError

    runs, records = [], []
    for a in (0.0, 30.0):
        for key, paper in rep.PAPER_TABLE3.items():
            runs.append(SimpleNamespace(values={"controller.A": a,
                                                "controller.lambda": list(paper["lambda"]),
                                                "controller.K": paper["K"],
                                                "controller.phi": paper["phi"]}))
            records.append({"row": (key, a)})
    forward = SimpleNamespace(name="table3", plan=SimpleNamespace(runs=runs), records=records)
    backward = SimpleNamespace(name="table3", plan=SimpleNamespace(runs=runs[::-1]),
                               records=records[::-1])
    for key in rep.PAPER_TABLE3:
        for a in (0.0, 30.0):
            assert rep._table3_record(forward, key, a) == {"row": (key, a)}
            assert rep._table3_record(backward, key, a) == {"row": (key, a)}
    partial = SimpleNamespace(name="table3", plan=SimpleNamespace(runs=runs[1:]),
                              records=records[1:])
    with pytest.raises(PumactlError, match="0 runs have"):
        rep._table3_record(partial, "data1", 0.0)


def test_the_claims_table_is_built_from_the_grouped_records():
    """REPRODUCTION.md's claims rows from fig7's and fig9's records, grouped by controller
    (a fast check of the report's wiring: the paired claim and the chatter row)."""
    from types import SimpleNamespace

    from pumactl.app.reproduce_report import claim_lines, claims_table

    def record(kind: str, sample: int, error: float, flips: float) -> dict:
        joints = {"ss_rms_error": [error, error, error], "tv_rate": [1.0, 2.0, 3.0],
                  "s_sign_change_rate": [flips, flips, flips]}
        return {"values": {"controller": {"type": kind}}, "sample": sample, "status": "ok",
                "metrics": {"rms_error": error, "joints": joints}}

    def experiment(name: str, better: float) -> SimpleNamespace:
        recs = [record("boundary_layer", s, 0.02 + 0.001 * s, 5.0) for s in range(4)]
        recs += [record("fuzzy_smc", s, 0.02 + 0.001 * s - better, 4.0) for s in range(4)]
        recs += [record("smc", s, 0.03, 400.0) for s in range(4)]
        return SimpleNamespace(name=name, records=recs)

    rows = claims_table({"fig7": experiment("fig7", 0.005), "fig9": experiment("fig9", 0.0)})
    text = "\n".join(rows)
    assert "400/s with sgn, 5/s with sat(s/phi)" in text
    assert "| the adaptive fuzzy SMC rejects the disturbance better | fuzzy_smc: holds" in text
    from pumactl.analysis.claims import claims
    from pumactl.app.reproduce import _groups

    found = claims(_groups(experiment("fig7", 0.005)))
    assert [c.variant for c in found] == ["fuzzy_smc", "smc"]
    assert claim_lines(found)[0].startswith("- **fuzzy_smc** against boundary-layer SMC")
