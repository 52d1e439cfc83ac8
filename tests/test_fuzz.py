"""Fuzz: random YAML documents and --set strings against every command that reads one.

Whatever the input, a command exits 0, 2 or 3 and never shows a traceback, and an
exit 2 leaves the output root exactly as it was. CI runs a bounded number of
examples (PUMACTL_FUZZ_EXAMPLES, default 40); a longer run is
``PUMACTL_FUZZ_EXAMPLES=10000 python -m pytest tests/test_fuzz.py -n 0``.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pumactl import spec
from pumactl.app import cli
from pumactl.spec.schema import describe_schema

from .conftest import CONFIGS

EXAMPLES = int(os.environ.get("PUMACTL_FUZZ_EXAMPLES", "40"))
KEYS = sorted({row[0] for row in describe_schema(spec.Scenario)})
SECTIONS = sorted({k.split(".")[0] for k in KEYS})
SWEEP_KEYS = ["name", "set", "grid", "zip", "monte_carlo", "keep_series", "bounds",
              "batch_size", "max_runs"]

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                    st.sampled_from(["rk4", "numpy", "fuzzy_smc", "smc", "step", "sine",
                                     "band_limited_noise", "uniform", "fixed", "torque"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


def _nest(pairs: dict) -> dict:
    out: dict = {}
    for key, value in pairs.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                break
            node = child
        else:
            node[parts[-1]] = value
    return out


scenario_docs = st.dictionaries(st.sampled_from(KEYS), values, max_size=5).map(_nest)
documents = st.one_of(
    scenario_docs.map(lambda d: spec.yamlio.yaml.safe_dump(d)),
    st.dictionaries(st.sampled_from(SECTIONS + ["bogus"]), values, max_size=4).map(
        lambda d: spec.yamlio.yaml.safe_dump(d)),
    st.text(max_size=120),  # whatever the parser makes of it
)
set_strings = st.lists(st.one_of(
    st.tuples(st.sampled_from(KEYS), values).map(
        lambda kv: f"{kv[0]}={spec.yamlio.yaml.safe_dump(kv[1], default_flow_style=True)}"
        .strip().replace("\n...", "")),
    st.text(max_size=20)), max_size=3)


def invoke(args: list[str]) -> tuple[int, str]:
    """``pumactl ARGS`` in this process: its exit code and what it printed on stderr."""
    err = io.StringIO()
    argv = sys.argv
    sys.argv = ["pumactl", *args]
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            cli.main()
        code = 0
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 0
    finally:
        sys.argv = argv
    return code, err.getvalue()


def snapshot(root: Path) -> dict:
    return {p.relative_to(root): (p.read_bytes() if p.is_file() else None)
            for p in root.rglob("*")}


def check(args: list[str], root: Path) -> None:
    before = snapshot(root)
    code, err = invoke(args)
    assert code in (0, 2, 3), (code, args, err)
    assert "Traceback" not in err, err
    if code == 2:
        assert snapshot(root) == before, args


FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FUZZ
@given(text=documents, sets=set_strings)
def test_validate_and_run_take_any_document(tmp_path, text, sets):
    path = tmp_path / "doc.yaml"
    path.write_text(text, encoding="utf-8")
    root = tmp_path / "out"
    root.mkdir(exist_ok=True)
    flags = [x for s in sets for x in ("--set", s)]
    check(["validate", str(path), *flags], root)
    # the last --set wins: keep every run short, whatever the document asked for
    check(["run", str(path), "--out", str(root), "--no-plots", *flags,
           "--set", "sim.duration=0.02", "--set", "sim.engine=auto"], root)


sweep_docs = st.fixed_dictionaries(
    {"base": st.just(str(CONFIGS / "step.yaml"))},
    optional={"name": st.text(max_size=12), "set": st.dictionaries(
        st.sampled_from(KEYS), values, max_size=2),
        "grid": st.dictionaries(st.sampled_from(KEYS), st.lists(scalars, max_size=3),
                                max_size=2),
        "monte_carlo": st.fixed_dictionaries({}, optional={
            "samples": st.integers(-2, 3), "seed": st.integers(-5, 5),
            "plant": st.booleans(), "noise": st.booleans(), "plant_fraction": scalars}),
        "keep_series": st.one_of(st.sampled_from(["none", "all", "x"]),
                                     st.lists(st.integers(-2, 5), max_size=3)),
        "bounds": st.dictionaries(st.sampled_from(["rms_error", "tv_rate", "nope"]), scalars,
                                  max_size=2),
        "batch_size": scalars})


@FUZZ
@given(doc=sweep_docs)
def test_sweep_takes_any_spec(tmp_path, doc):
    doc.setdefault("set", {})
    if isinstance(doc["set"], dict):
        doc["set"] = {**doc["set"], "sim.duration": 0.02}
    path = tmp_path / "sweep.yaml"
    path.write_text(spec.yamlio.yaml.safe_dump(doc), encoding="utf-8")
    root = tmp_path / "sweeps"
    root.mkdir(exist_ok=True)
    out = root / f"s{len(list(root.iterdir()))}"
    check(["validate", str(path)], root)
    check(["sweep", str(path), "--out", str(out), "--executor", "serial", "--no-plots",
           "--no-progress"], root)


@pytest.mark.parametrize("kind", ["scenario", "sweep", "bogus"])
def test_schema_any_kind(tmp_path, kind):
    check(["schema", kind], tmp_path)
