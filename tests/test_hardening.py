"""Hostile and careless input (issue 11): each case is one line, exit 2, nothing written.

The cases here are the ones the output-folder policy and the input limits already
cover; the fault-injection cases (full disk, signals, resume) are still to come.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from pumactl import spec
from pumactl.spec.yamlio import MAX_FILE_BYTES

from .conftest import CONFIGS, ROOT


def pumactl(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "pumactl", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120, check=False)


def one_line_exit_2(res, *fragments):
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert "Traceback" not in res.stderr + res.stdout
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


THOUSAND = ", ".join(map(str, range(1, 1001)))
BOMB = "\n".join([f"{c}: &{c} [{', '.join(['*' + p] * 10)}]"
                  for p, c in zip("abcdef", "bcdefg", strict=True)])


@pytest.mark.parametrize(("text", "fragments"), [
    ("controller:\n  K: 3\n  phi: 0.1\n  K: 5\n", ["K: duplicate key (lines 2 and 4)"]),
    ("a: " + "[" * 100_000, ["nested deeper than the parser can follow"]),
    ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + BOMB + "\n", ["more than 1,000,000 values"]),
    ("sim: {duration: " + "1" + "0" * 1000 + "}\n", ["sim.duration: must be a finite number"]),
    ("seed: -1\n", ["seed: must be zero or positive"]),
    ("disturbance: {type: band_limited_noise, seed: -3}\n", ["disturbance.seed"]),
    ("sim: {substeps: 1000000000}\n", ["sim.substeps: must be from 1 to 10000"]),
    ("plant: {uncertainty: {mode: uniform, fraction: 100}}\n",
     ["plant.uncertainty.fraction: must be below 1.98", "I9"]),
])
def test_bad_documents_are_one_line_and_write_nothing(tmp_path, text, fragments):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    for command in (["validate", path], ["run", path, "--out", out]):
        one_line_exit_2(pumactl(*command), str(path), *fragments)
    assert not out.exists()


def test_a_huge_file_is_refused_before_it_is_parsed(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("#" * (MAX_FILE_BYTES + 1))
    one_line_exit_2(pumactl("validate", path), "MiB; a config file is at most 10 MiB")


@pytest.mark.parametrize(("body", "fragments"), [
    (f"grid: {{controller.K: [{THOUSAND}], controller.phi: [{THOUSAND}]}}",
     ["max_runs: the spec expands to 1,000,000 runs"]),
    ("monte_carlo: {samples: 1000000000000}", ["1,000,000,000,000 runs"]),
    ("keep_timeseries: [0, 5]", ["keep_timeseries: run indices [5] are outside 0..0"]),
    ("monte_carlo: {samples: 2, q0: {low: [1, 0, 0], high: [0, 0, 0]}}",
     ["monte_carlo.q0.low: is above high on joint(s) [1]"]),
    ("monte_carlo: {plant: true, plant_fraction: 5}", ["monte_carlo.plant_fraction"]),
    ("monte_carlo: {seed: -1}", ["monte_carlo.seed: must be zero or positive"]),
])
def test_sweeps_are_bounded_before_anything_runs(tmp_path, body, fragments):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {CONFIGS / 'step.yaml'}\n{body}\n")
    out = tmp_path / "out"
    one_line_exit_2(pumactl("validate", path), *fragments)
    one_line_exit_2(pumactl("sweep", path, "--out", out, "--no-progress"), *fragments)
    assert not out.exists()


@pytest.mark.parametrize("command", [
    ["sweep", CONFIGS / "sweeps" / "ci.yaml", "--no-progress"],
    ["reproduce", "--quick"],
])
def test_out_pointing_at_a_file_is_one_line(tmp_path, command):
    target = tmp_path / "a-file"
    target.write_text("mine")
    one_line_exit_2(pumactl(*command, "--out", target), "exists and is not a folder")
    assert target.read_text() == "mine"


def test_hdl_report_on_a_bad_manifest_is_one_line(tmp_path):
    (tmp_path / "manifest.json").write_text("{bad")
    one_line_exit_2(pumactl("hdl-report", tmp_path, "--no-synth"), "not a readable export")
    (tmp_path / "manifest.json").write_text('{"a": 1}')
    one_line_exit_2(pumactl("hdl-report", tmp_path, "--no-synth"), "missing config_hash")


def test_hdl_explore_on_a_non_fpga_config_writes_nothing(tmp_path):
    out = tmp_path / "explore"
    one_line_exit_2(pumactl("hdl-explore", CONFIGS / "step.yaml", "--out", out, "--quick"),
                    "controller.type: the FPGA design is the model-free fuzzy SMC")
    assert not out.exists()


def test_a_long_name_is_shortened_not_fatal(tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text(f"name: {'x' * 300}\nsim: {{duration: 0.05}}\n")
    res = pumactl("run", path, "--out", tmp_path / "out", "--no-plots")
    assert res.returncode == 0, res.stderr
    (folder,) = (tmp_path / "out").iterdir()
    assert len(folder.name) < 130


def test_duplicate_keys_in_a_set_value_are_refused():
    with pytest.raises(spec.ConfigError, match="duplicate key"):
        spec.parse_override("controller={K: 1, K: 2}", "f.yaml")
