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


def validate_then(tmp_path: Path, doc: dict, command: str, *flags: str) -> None:
    """Write the spec ``doc``, then :func:`check` ``validate`` on it and ``command`` into
    a new folder of this example's output root."""
    path = tmp_path / f"{command}.yaml"
    path.write_text(spec.yamlio.yaml.safe_dump(doc), encoding="utf-8")
    root = tmp_path / f"{command}-out"
    root.mkdir(exist_ok=True)
    out = root / f"{len(list(root.iterdir()))}"
    check(["validate", str(path)], root)
    check([command, str(path), "--out", str(out), *flags], root)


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
    validate_then(tmp_path, doc, "sweep", "--executor", "serial", "--no-plots",
                  "--no-progress")


@pytest.mark.parametrize("kind", ["scenario", "sweep", "bogus"])
def test_schema_any_kind(tmp_path, kind):
    check(["schema", kind], tmp_path)


# --- tune specs ----------------------------------------------------------------------------
SEARCHABLE = ["controller.K", "controller.phi", "controller.lambda", "controller.KD",
              "controller.rate", "sim.dt", "plant.payload", "nope.key"]
METRICS = ["ss_rms_error", "tv_rate", "rms_error", "peak_torque", "nope"]
boxes = st.fixed_dictionaries(
    {"low": st.one_of(scalars, st.lists(scalars, max_size=4)),
     "high": st.one_of(scalars, st.lists(scalars, max_size=4))},
    optional={"scale": st.sampled_from(["log", "linear", "x"]), "per_joint": st.booleans()})
tune_docs = st.fixed_dictionaries(
    {"base": st.just(str(CONFIGS / "step.yaml")),
     "parameters": st.dictionaries(st.sampled_from(SEARCHABLE), boxes, max_size=3)},
    optional={
        "name": st.text(max_size=12),
        "objective": st.fixed_dictionaries({}, optional={
            "terms": st.one_of(st.dictionaries(st.sampled_from(METRICS), scalars, max_size=2),
                               st.lists(st.sampled_from(METRICS), max_size=3), scalars),
            "aggregate": st.one_of(st.sampled_from(["mean", "worst", "x"]),
                                   st.fixed_dictionaries({"cvar": scalars}))}),
        "constraints": st.dictionaries(st.sampled_from(METRICS), scalars, max_size=2),
        "monte_carlo": st.fixed_dictionaries({}, optional={
            "samples": st.integers(-1, 2), "seed": st.integers(-2, 3),
            "noise": st.booleans(), "plant": st.booleans()}),
        "optimizer": st.fixed_dictionaries({}, optional={
            "method": st.sampled_from(["auto", "cmaes", "de", "nsga2", "x"]),
            "population": st.integers(-1, 6), "generations": st.integers(-1, 2),
            "evaluations": st.integers(-1, 8),
            "seed": st.one_of(st.integers(-1, 3), st.just(2**32 - 2), st.just(2**32),
                              st.just(2**70)),
            "sigma0": scalars}),
        "held_out": st.fixed_dictionaries({}, optional={
            "samples": st.integers(-1, 3), "seed": st.integers(-1, 1001)}),
        "max_runs": st.integers(-1, 200),
        "misspelt": scalars})


@FUZZ
@given(doc=tune_docs)
def test_tune_takes_any_spec(tmp_path, doc):
    doc["set"] = {"sim.duration": 0.05}  # short runs, whatever else the spec says
    validate_then(tmp_path, doc, "tune", "--no-plots")


# --- tool overrides ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def export_folder(tmp_path_factory):
    """A small export (SMC only, no checks, no synthesis) for hdl-report to rebuild."""
    folder = tmp_path_factory.mktemp("fuzz-export") / "x"
    code, err = invoke(["export-vhdl", "--out", str(folder), "--set",
                        "controller.estimators=[]", "--vectors", "5", "--no-check",
                        "--no-synth"])
    assert code == 0, err
    return folder


tool_outputs = st.one_of(st.binary(max_size=40), st.sampled_from([
    b"Yosys 0.55", b"nextpnr-ecp5 -- Next Generation Place and Route (Version 0.8)",
    b"GHDL 4.1.0", b"Yosys 0.1", b"\xff\xfe", b""]))
tool_actions = st.sampled_from(["nothing", "garbage-files", "empty-files", "sleep", "child"])


def _tool_script(folder: Path, name: str, version: bytes, action: str, code: int) -> Path:
    """A stand-in tool: prints ``version`` for --version; otherwise does ``action`` in its
    working folder and exits ``code``."""
    (folder / f"{name}.version").write_bytes(version)
    work = {"nothing": "",
            "garbage-files": "printf '{\\377' > stat.json; printf 'x' > netlist.json; "
                             "for f in route-*.json; do :; done; printf '\\377' > proof.log",
            "empty-files": ": > stat.json; : > netlist.json",
            "sleep": "sleep 30",
            "child": "sleep 30 & printf 'started\\n'"}[action]
    script = folder / name
    script.write_text(f"#!/bin/sh\ncase \"$1\" in --version) cat {folder}/{name}.version;;\n"
                      f"*) {work}; exit {code};; esac\n")
    script.chmod(0o755)
    return script


overrides = st.fixed_dictionaries({
    "kind": st.sampled_from(["script", "script", "text", "empty"]),
    "text": st.text(max_size=30), "version": tool_outputs, "action": tool_actions,
    "code": st.integers(0, 3)})


@pytest.mark.slow  # an export first, then a report rebuilt per example
@FUZZ
@given(yosys=overrides, nextpnr=overrides, ghdl=overrides)
def test_hdl_report_takes_any_tool_override(tmp_path, export_folder, monkeypatch, yosys,
                                            nextpnr, ghdl):
    """Every tool is a stand-in (a script that misbehaves, random text, or disabled), so
    no real tool runs; whatever they do, hdl-report exits 0, 2 or 3 without a traceback."""
    from hdl_gen.toolchain import tools

    for env, o in (("PUMACTL_YOSYS", yosys), ("PUMACTL_NEXTPNR", nextpnr),
                   ("PUMACTL_GHDL", ghdl)):
        if o["kind"] == "script":
            value = str(_tool_script(tmp_path, env.lower(), o["version"], o["action"],
                                     o["code"]))
        else:
            value = o["text"].replace("\x00", "") if o["kind"] == "text" else ""
        monkeypatch.setenv(env, value)
    tools.find.cache_clear()
    try:
        code, err = invoke(["hdl-report", str(export_folder), "--tool-timeout", "2"])
    finally:
        tools.find.cache_clear()
    assert code in (0, 2, 3), (code, yosys, nextpnr, ghdl, err)
    assert "Traceback" not in err, err
