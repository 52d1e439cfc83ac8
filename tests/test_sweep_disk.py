"""A sweep's disk: ``validate`` estimates it (records and kept series) and warns past
1 GiB; the sweep refuses, before it runs, when the disk lacks the space."""

from __future__ import annotations

import shutil
from collections import namedtuple

from .test_sweep import write_spec

BIG = """
name: big
keep_series: all
monte_carlo: {samples: 10000, seed: 1, noise: true}
"""


def test_validate_estimates_a_big_sweeps_disk_and_warns(cli, tmp_path):
    res = cli("validate", write_spec(tmp_path, BIG))
    assert res.returncode == 0, res.stderr
    out = res.stdout + res.stderr
    disk = next(line for line in out.splitlines() if line.strip().startswith("disk:"))
    # 10,000 runs x 10,001 rows x 22 values x 14 B: 28.7 GiB, the records besides
    assert "28.7 GiB" in disk and "10000 runs" in disk, disk
    assert "warning: this sweep writes about" in out


def test_a_small_sweep_has_an_estimate_and_no_warning(cli, tmp_path):
    res = cli("validate", write_spec(tmp_path, "name: small\nmonte_carlo: {samples: 3}\n"))
    assert res.returncode == 0 and "disk: about" in res.stdout
    assert "warning" not in res.stdout + res.stderr


def test_a_sweep_that_does_not_fit_is_refused_and_writes_nothing(cli, tmp_path, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(2**30, 2**30 - 2**20, 2**20))
    spec = write_spec(tmp_path, "name: tight\nkeep_series: all\nset: {sim.duration: 1.0}\n"
                      "monte_carlo: {samples: 4, seed: 1}\n")
    out = tmp_path / "s"
    res = cli("sweep", spec, "--out", out, "--no-progress", "--executor", "serial")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "would write about" in lines[0] and "1.0 MiB free" in lines[0]
    assert not out.exists()
