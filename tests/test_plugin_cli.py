"""The FPGA side is a real plugin: its commands arrive through the registry, and with the
plugin absent or broken every simulation command still works and the FPGA commands are
missing with a one-line reason. Also: keys renamed in the one vocabulary still read."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import CONFIGS, ROOT, TIMEOUT

# Hide hdl_gen from a fresh interpreter (absent: not importable; broken: its plugin
# module raises on import), then run the console script's main() with the arguments.
HIDE = """
import sys, importlib.abc
mode = sys.argv.pop(1)
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if mode == "absent" and (name == "hdl_gen" or name.startswith("hdl_gen.")):
            raise ModuleNotFoundError(f"No module named {name!r}")
        if mode == "broken" and name == "hdl_gen.plugin":
            raise RuntimeError("broken on purpose")
sys.meta_path.insert(0, Hide())
sys.argv[0] = "pumactl"
from pumactl.app.cli import main
main()
"""


def hidden(mode: str, *args, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", HIDE, mode, *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=TIMEOUT, check=False)


def test_the_fpga_commands_come_from_the_plugin(cli):
    from pumactl.spec import registry

    names = {p.name: p for p in registry.plugins()}
    assert names["hdl_gen"].commands is not None and names["hdl_gen"].describe is not None
    res = cli("--help")
    for command in ("export-vhdl", "hdl-report", "hdl-explore", "hdl-ranges"):
        assert command in res.stdout


@pytest.mark.parametrize("mode", ["absent", "broken"])
def test_without_the_plugin_the_simulation_commands_work_and_fpga_ones_say_why(tmp_path, mode):
    run = hidden(mode, "run", CONFIGS / "step.yaml", "--out", tmp_path / "runs",
                 "--set", "sim.duration=0.2", "--no-plots")
    assert run.returncode == 0, run.stderr
    assert "status: ok" in run.stdout and len(list((tmp_path / "runs").iterdir())) == 1
    assert "Traceback" not in run.stderr
    if mode == "absent":  # the other commands, once: they go through the same registry
        validate = hidden(mode, "validate", CONFIGS / "sweeps" / "ci.yaml")
        assert validate.returncode == 0 and ": ok, sweep" in validate.stdout, validate.stderr
        sweep = tmp_path / "sweep.yaml"
        sweep.write_text(f"base: {CONFIGS / 'step.yaml'}\nset: {{sim.duration: 0.2}}\n"
                         "grid: {controller.K: [20, 30]}\n")
        swept = hidden(mode, "sweep", sweep, "--out", tmp_path / "sw", "--no-plots",
                       "--no-progress", "--executor", "serial")
        assert swept.returncode == 0, swept.stderr
        assert "export-vhdl" not in hidden(mode, "--help").stdout
    missing = hidden(mode, "export-vhdl", "--out", tmp_path / "fpga")
    assert missing.returncode == 2
    lines = missing.stderr.strip().splitlines()
    line = lines[-1]
    assert line.startswith("error:") and "No such command 'export-vhdl'" in line
    assert "plugin 'hdl' (hdl_gen.plugin:PLUGIN) did not load" in line
    assert ("No module named" if mode == "absent" else "broken on purpose") in line
    assert all(x.startswith(("warning:", "error:")) for x in lines), lines  # one line each
    assert not (tmp_path / "fpga").exists()


def test_a_scenario_with_an_hdl_section_is_refused_in_one_line_without_the_plugin(tmp_path):
    res = hidden("absent", "validate", CONFIGS / "fpga.yaml")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "hdl: unknown key" in res.stderr.strip().splitlines()[-1]


def test_old_key_names_still_read_with_a_one_line_deprecation(cli, tmp_path):
    old = tmp_path / "old.yaml"
    old.write_text("sim: {duration: 0.2}\noutput: {timeseries: false}\n")
    res = cli("run", old, "--out", tmp_path / "runs", "--no-plots")
    assert res.returncode == 0, res.stderr
    assert (f"warning: {old}: output.timeseries: deprecated key, now output.series (the old "
            "name still works)") in res.stderr
    folder = next((tmp_path / "runs").iterdir())
    assert not (folder / "timeseries.csv").exists()  # read as output.series: false
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(f"base: {CONFIGS / 'step.yaml'}\nset: {{sim.duration: 0.2}}\n"
                     "keep_timeseries: all\n")
    res = cli("sweep", sweep, "--out", tmp_path / "sw", "--no-plots", "--no-progress",
              "--executor", "serial")
    assert res.returncode == 0, res.stderr
    assert "keep_timeseries: deprecated key, now keep_series" in res.stderr
    assert len(list((tmp_path / "sw" / "timeseries").glob("*.csv"))) == 1
    both = tmp_path / "both.yaml"
    both.write_text("output: {timeseries: false, series: true}\n")
    res = cli("validate", both)
    assert res.returncode == 2 and "output.timeseries: the former name of 'series'" in res.stderr


def test_the_json_schema_knows_the_old_names_as_deprecated():
    from pumactl.spec import json_schema

    output = json_schema("scenario")["properties"]["output"]["properties"]
    assert output["series"]["type"] == "boolean"
    assert output["timeseries"]["deprecated"] is True
