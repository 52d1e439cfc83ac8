"""The command line, end to end, as a user types it."""

from __future__ import annotations

import json
import subprocess

import pytest
import yaml

from pumactl.sim import timeseries_header

from .conftest import CONFIGS

SHIPPED = sorted(p.name for p in CONFIGS.glob("*.yaml"))




def only_run_dir(root):
    runs = [p for p in root.iterdir()]
    assert len(runs) == 1, runs
    return runs[0]


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_config_runs(cli, tmp_path, name):
    res = cli("run", CONFIGS / name, "--out", tmp_path, "--set", "sim.duration=0.3",
                  "--no-plots")
    assert res.returncode == 0, res.stderr
    assert "status: ok" in res.stdout
    folder = only_run_dir(tmp_path)
    assert json.loads((folder / "metrics.json").read_text())["status"] == "ok"


def test_run_folder_contents(cli, tmp_path):
    res = cli("run", CONFIGS / "step_noise.yaml", "--out", tmp_path, "--set",
                  "sim.duration=1.5")
    assert res.returncode == 0, res.stderr
    folder = only_run_dir(tmp_path)
    assert f"run folder: {folder}" in res.stdout
    assert "ss_error" in res.stdout and "joint 3" in res.stdout
    names = {p.name for p in folder.iterdir()}
    assert names == {"config.resolved.yaml", "run.json", "timeseries.csv", "metrics.json",
                     "figures"}
    figures = {p.name for p in (folder / "figures").iterdir()}
    assert {"tracking.png", "error.png", "torque.png", "sliding_surface.png"} <= figures
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["status"] == "ok" and isinstance(metrics["rms_error"], float)
    assert all(len(v) == 3 for v in metrics["joints"].values())
    record = json.loads((folder / "run.json").read_text())
    assert record["seed"] == 0 and record["status"] == "ok"
    assert {"pumactl", "numpy", "scipy", "python"} <= set(record["versions"])
    assert "git_sha" in record and record["command"][1:3] == ["run", str(CONFIGS /
                                                                             "step_noise.yaml")]
    assert record["plant_params"]["I1"] == 1.43
    resolved = yaml.safe_load((folder / "config.resolved.yaml").read_text())
    assert resolved["sim"]["duration"] == 1.5 and resolved["controller"]["lambda"] == [3, 6, 6]
    lines = (folder / "timeseries.csv").read_text().splitlines()
    assert lines[0].split(",") == timeseries_header()
    assert len(lines) == 1 + 1501
    assert not list(tmp_path.glob(".tmp-*"))


def test_same_config_and_seed_give_byte_identical_timeseries(cli, tmp_path):
    for sub in ("a", "b"):
        res = cli("run", CONFIGS / "step_noise.yaml", "--out", tmp_path / sub, "--set",
                      "sim.duration=2", "--no-plots")
        assert res.returncode == 0, res.stderr
    a = (only_run_dir(tmp_path / "a") / "timeseries.csv").read_bytes()
    b = (only_run_dir(tmp_path / "b") / "timeseries.csv").read_bytes()
    assert a == b


def test_json_output_and_overrides(cli, tmp_path):
    res = cli("run", CONFIGS / "step.yaml", "--out", tmp_path, "--json", "--no-plots",
                  "--set", "controller.K=300", "--set", "controller.lambda=[3,6,6]",
                  "--set", "sim.duration=0.5")
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["status"] == "ok" and "run_dir" in data
    resolved = yaml.safe_load((only_run_dir(tmp_path) / "config.resolved.yaml").read_text())
    assert resolved["controller"]["K"] == [300.0] * 3


@pytest.mark.parametrize(("content", "args", "fragment"), [
    (None, [], "no such file"),
    ("controller: {K: [1, 2", [], "malformed YAML"),
    ("controller: {Kgain: 3}", [], "controller.Kgain: unknown key"),
    ("controller: {K: [1, 2]}", [], "controller.K: expected a scalar or 3 per-joint values"),
    ("controller: {phi: -0.1}", [], "controller.phi: must be positive"),
    ("controller: {K: .nan}", [], "controller.K: must be a finite number"),
    ("controller: {rate: 0}", [], "controller.rate: must be positive"),
    ("sim: {duration: 1.0e+9}", [], "sim.duration:"),
    ("", ["--set", "controller.K=-5"], "controller.K: must be positive"),
    ("", ["--set", "nonsense"], "expected KEY=VALUE"),
])
def test_bad_input_one_line_exit_2_nothing_written(cli, tmp_path, content, args, fragment):
    path = tmp_path / "bad.yaml"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "out"
    res = cli("run", path, "--out", out, *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and str(path) in lines[0] and fragment in lines[0]
    assert "Traceback" not in res.stderr + res.stdout
    assert not out.exists()


def test_validate(cli, tmp_path):
    res = cli("validate", CONFIGS / "step_noise.yaml")
    assert res.returncode == 0 and "ok" in res.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim: {substeps: 0}")
    res = cli("validate", bad)
    assert res.returncode == 2 and "sim.substeps" in res.stderr


def test_diverged_run_is_written_with_status_and_exit_3(cli, tmp_path):
    cfg = tmp_path / "wild.yaml"
    cfg.write_text("controller: {type: smc, K: 1.0e+4, rate: 20}\nsim: {duration: 5}\n")
    res = cli("run", cfg, "--out", tmp_path / "out", "--no-plots")
    assert res.returncode == 3
    assert "status: diverged at t =" in res.stdout and "joint" in res.stdout
    assert "Traceback" not in res.stderr
    folder = only_run_dir(tmp_path / "out")
    assert json.loads((folder / "metrics.json").read_text())["status"] == "diverged"
    record = json.loads((folder / "run.json").read_text())
    assert record["divergence"]["time"] > 0 and record["divergence"]["joint"] in (1, 2, 3)


def test_version_and_help(cli):
    res = cli("--version")
    assert res.returncode == 0 and res.stdout.startswith("pumactl ")
    res = cli("--help")
    assert res.returncode == 0 and "run" in res.stdout and "validate" in res.stdout


def test_console_script_is_installed():
    res = subprocess.run(["pumactl", "--version"], capture_output=True, text=True, check=False)
    assert res.returncode == 0


def test_validate_a_sweep_spec_prints_runs_batches_and_memory(cli, tmp_path):
    res = cli("validate", CONFIGS / "paper" / "fig5.yaml")
    assert res.returncode == 0, res.stderr
    assert "ok, sweep 'fig5': 7 runs" in res.stdout
    assert "batches" in res.stdout and "MiB" in res.stdout
    bad = tmp_path / "sweep.yaml"
    bad.write_text(f"base: {CONFIGS / 'step.yaml'}\ngrid: {{controller.K: [10, -1]}}\n")
    res = cli("validate", bad)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "run 1: controller.K=-1" in res.stderr and "must be positive" in res.stderr


def test_configs_lists_and_copies_editable_configs_that_run(cli, tmp_path):
    res = cli("configs")
    assert res.returncode == 0 and "step_noise.yaml" in res.stdout
    assert "paper/fig5.yaml" in res.stdout
    dest = tmp_path / "mine"
    res = cli("configs", "copy", dest)
    assert res.returncode == 0, res.stderr
    copied = sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*.yaml"))
    assert copied == sorted(p.relative_to(CONFIGS).as_posix() for p in CONFIGS.rglob("*.yaml"))
    edited = (dest / "step.yaml").read_text().replace("seed: 0", "seed: 5")
    (dest / "step.yaml").write_text(edited)
    res = cli("run", dest / "step.yaml", "--out", tmp_path / "r", "--set",
                  "sim.duration=0.2", "--no-plots", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = cli("validate", dest / "sweeps" / "ci.yaml", cwd=tmp_path)  # base found beside it
    assert res.returncode == 0, res.stderr
    res = cli("configs", "copy", dest)  # a folder with content is refused
    assert res.returncode == 2 and "not empty" in res.stderr


def test_a_shipped_config_is_found_from_any_folder(pumactl, tmp_path):
    res = pumactl("validate", "configs/step_noise.yaml", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = pumactl("validate", "step_noise.yaml", cwd=tmp_path)  # no configs/ prefix: not replaced
    assert res.returncode == 2 and "no such file" in res.stderr


def test_a_sweep_name_cannot_write_outside_the_output_root(cli, tmp_path):
    # issue 11's report: the sweep folder was built from the raw name
    spec = tmp_path / "s.yaml"
    spec.write_text(f'name: "../../../../../../escaped"\nbase: {CONFIGS / "step.yaml"}\n'
                    "set: {sim.duration: 0.05}\n")
    work = tmp_path / "work"
    work.mkdir()
    res = cli("sweep", spec, "--executor", "serial", "--no-plots", "--no-progress", cwd=work)
    assert res.returncode == 0, res.stderr
    (folder,) = (work / "results" / "sweeps").iterdir()
    assert folder.name.endswith("-escaped") and (folder / "summary.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml", "work"]
