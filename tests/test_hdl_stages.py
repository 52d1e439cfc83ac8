"""The export as stages: each writes its record, the manifest lists them, the report
renders records and runs no tool, and a stage runs again alone."""

from __future__ import annotations

import json
import subprocess

import pytest

from hdl_gen.flow import report, stages
from hdl_gen.flow.export import export
from hdl_gen.flow.stages import record
from hdl_gen.toolchain import tools
from pumactl import spec
from tests.conftest import CONFIGS

SMC = CONFIGS / "fpga_smc.yaml"


@pytest.fixture
def exported(tmp_path):
    """A small export (20 vectors, GHDL and Icarus where installed) and its back end
    without synthesis."""
    folder = tmp_path / "x"
    export(spec.load(SMC), folder, source=str(SMC), n_vectors=20, progress=lambda _t: None)
    stages.back_end(folder, run_synthesis=False, progress=lambda _t: None)
    return folder


def test_the_registry_names_every_stage_once_in_order():
    assert tuple(stages.STAGES) == stages.ALL
    assert stages.ALL[:3] == stages.FRONT and stages.ALL[3:9] == stages.BACK


def test_every_stage_leaves_a_record_and_the_manifest_lists_them(exported):
    manifest = json.loads((exported / "manifest.json").read_text())
    ran = [s for s in stages.ALL if record.read(exported, s) is not None]
    assert ran == [s for s in stages.ALL if s != "bitstream"]
    assert list(manifest["flow"]) == [s for s in ran]
    convert = record.read(exported, "convert")
    assert convert.ran and set(convert.outputs) >= {"pumactl_controller.vhd",
                                                    "pumactl_controller.v"}
    assert convert.inputs == {"config.resolved.yaml": record.digest(
        exported / "config.resolved.yaml")}
    synth = manifest["flow"]["synthesise"]
    assert synth == {"ran": False, "reason": "skipped (--no-synth)", "failed": False,
                     "tools": {}, "commands": [], "record": "stages/synthesise.json"}
    if tools.find("iverilog").found:  # the simulators' commands, relative to the folder
        sim = manifest["flow"]["simulate"]
        assert "iverilog" in sim["tools"] and any(c.startswith(
            tools.find("iverilog").command[0]) for c in sim["commands"])
        assert not any(str(exported.parent) in c for c in sim["commands"])


def test_the_report_renders_records_and_runs_no_tool(exported, monkeypatch):
    def refuse(*_a, **_k):
        raise AssertionError("the report ran a tool")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    monkeypatch.setattr(tools, "run", refuse)
    before = json.loads((exported / "report.json").read_text())
    (exported / "report.json").unlink()
    rendered = report.render(exported)
    assert rendered == before
    assert rendered["synthesis"] == {"ran": False, "reason": "skipped (--no-synth)"}
    assert rendered["route"]["reason"] == "needs the synthesis: skipped (--no-synth)"


def test_a_section_whose_stage_never_ran_names_the_command(exported):
    record.path_of(exported, "route").unlink()
    r = report.render(exported)["route"]
    assert not r["ran"] and f"pumactl hdl-stage route {exported}" in r["reason"]


def test_a_changed_input_makes_a_record_stale(exported):
    v = exported / "pumactl_controller.v"
    v.write_text(v.read_text() + "// edited\n")
    r = report.render(exported)
    assert r["stale"]["vectors"] == ["pumactl_controller.v"]
    assert "pumactl_controller.v" in r["stale"]["simulate"]
    assert "stale: the vectors record predates pumactl_controller.v" in \
        (exported / "report.md").read_text()


def test_a_stage_runs_again_alone(exported, cli):
    vectors = (exported / "vectors.txt").read_bytes()
    first = record.read(exported, "vectors")
    result = cli("hdl-stage", "vectors", exported)
    assert result.returncode == 0, result.stderr
    assert "vectors: ran" in result.stdout
    again = record.read(exported, "vectors")
    # as many vectors as the export wrote, from the same seed: the same bytes
    assert (exported / "vectors.txt").read_bytes() == vectors
    assert again.result == first.result and again.outputs == first.outputs
    assert "stale" not in json.loads((exported / "report.json").read_text())


def test_a_stage_that_raises_leaves_a_failed_record(exported, monkeypatch):
    def broken(_ctx):
        raise OSError("disk on fire")

    monkeypatch.setitem(stages.STAGES, "estimate", stages.Stage("estimate", broken, (), ()))
    with pytest.raises(OSError, match="disk on fire"):
        stages.run("estimate", exported, progress=lambda _t: None)
    rec = record.read(exported, "estimate")
    assert rec.failed and not rec.ran and rec.reason == "disk on fire"
    manifest = json.loads((exported / "manifest.json").read_text())
    assert manifest["flow"]["estimate"]["failed"]


def test_an_unknown_stage_is_one_line_exit_2(exported, cli):
    result = cli("hdl-stage", "synthesize", exported)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1
    assert "not a stage; one of convert, vectors" in result.stderr


def test_a_damaged_record_is_named(exported):
    record.path_of(exported, "prove").write_text("{not json")
    with pytest.raises(spec.PumactlError, match=r"stages/prove.json: not a stage record"):
        report.render(exported)
