"""YAML 1.1 against 1.2: a plain scalar the two read differently is refused in one line
that gives both readings and the fix, in a file or a ``--set``; nothing is guessed."""

from __future__ import annotations

import pytest

from pumactl.spec.yamlio import yaml_load


@pytest.mark.parametrize("value, said", [
    ("020", "octal in YAML 1.1 and decimal in YAML 1.2; write it without the zero (20)"),
    ("-007", "write it without the zero (7)"),
    ("yes", "'yes' is a boolean in YAML 1.1 and a string in YAML 1.2"),
    ("Off", "'Off' is a boolean in YAML 1.1"),
    ("1:30", "sexagesimal"),
    ("0b101", "binary integer exists in YAML 1.1 only"),
    ("1_000", "digits with underscores"),
    ("1_000.5", "digits with underscores"),
    ("0o17", "an octal integer in YAML 1.2 and a string in YAML 1.1"),
])
def test_a_value_read_two_ways_is_refused_in_one_line(cli, tmp_path, value, said):
    res = cli("run", "configs/step_noise.yaml", "--set", f"hdl.word_length={value}",
              "--out", tmp_path / "r")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0], lines
    assert "hdl.word_length" in lines[0] and not (tmp_path / "r").exists()


@pytest.mark.parametrize("text, value", [
    ("20", 20), ("0", 0), ("-0", 0), ("0x1F", 31), ("true", True), ("false", False),
    ("'020'", "020"), ("'yes'", "yes"), ("1e-3", 0.001), ("0.5", 0.5), (".inf", float("inf")),
])
def test_what_both_read_alike_still_reads(text, value):
    assert yaml_load(f"v: {text}")["v"] == value


def test_a_merge_key_is_refused_with_its_line(cli, tmp_path):
    path = tmp_path / "merge.yaml"
    path.write_text("gains: &g {K: 30}\ncontroller:\n  <<: *g\n  type: smc\n")
    res = cli("validate", path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0], lines
    assert "merge key (<<) exists in YAML 1.1 only" in lines[0] and "line 3" in lines[0]
