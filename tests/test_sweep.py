"""Sweeps: expansion, executors, resume after an interrupt, outputs and bounds."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from pumactl.app import sweep
from pumactl.batch.plan import run_id
from pumactl.spec.errors import ConfigError, PumactlError

from .conftest import CONFIGS, ROOT, sigint_default
from .record_log import recorded_ids


def write_spec(tmp_path, text: str, name: str = "sweep.yaml"):
    path = tmp_path / name
    path.write_text(f"base: {CONFIGS / 'step_noise.yaml'}\n" + text)
    return path


SMALL = """
name: small
set: {sim.duration: 0.5}
grid:
  controller.K: [30, 100]
  controller.lambda: [[3, 6, 6], [6, 12, 12]]
zip:
  controller.phi: [0.05, 0.1]
  controller.A: [10, 30]
monte_carlo:
  {samples: 2, seed: 5, plant: true, noise: true, q0: {low: [-0.1, 0, 0], high: [0.1, 0, 0]}}
batch_size: 3
"""


def test_expansion_counts_values_and_ids(tmp_path):
    plan = sweep.load(write_spec(tmp_path, SMALL))
    assert len(plan.runs) == 2 * 2 * 2 * 2  # grid 2 x 2, zip 2, samples 2
    assert plan.swept_keys == ("controller.K", "controller.lambda", "controller.phi",
                               "controller.A")
    first = plan.runs[0]
    assert first.values == {"controller.K": 30, "controller.lambda": [3, 6, 6],
                            "controller.phi": 0.05, "controller.A": 10}
    assert first.scenario.controller.K == (30.0,) * 3
    assert first.scenario.plant.uncertainty.mode == "uniform"
    assert -0.1 <= first.scenario.sim.q0[0] <= 0.1
    # the two samples of a group differ in plant, noise seed and q0, not in gains
    a, b = plan.runs[0], plan.runs[1]
    assert a.group == b.group and (a.sample, b.sample) == (0, 1)
    assert a.scenario.seed != b.scenario.seed
    assert a.scenario.controller == b.scenario.controller
    # ids are hashes of the resolved config: stable, and unique here
    assert len({r.run_id for r in plan.runs}) == len(plan.runs)
    assert sweep.load(write_spec(tmp_path, SMALL)).runs[5].run_id == plan.runs[5].run_id
    assert run_id(plan.runs[5].scenario) == plan.runs[5].run_id


@pytest.mark.parametrize(("text", "fragment"), [
    ("grid: {controller.K: [30, -1]}", "run 1: controller.K=-1): controller.K: must be positive"),
    ("grid: {controller.Kx: [1]}", "controller.Kx: unknown key"),
    ("zip: {controller.K: [1, 2], controller.phi: [0.1]}", "same length"),
    ("monte_carlo: {samples: 0}", "monte_carlo.samples: must be at least 1"),
    ("bounds: {rmse: 1}", "unknown metric"),
    ("keep_series: some", "keep_series"),
])
def test_bad_sweep_specs(tmp_path, text, fragment):
    with pytest.raises(ConfigError) as info:
        sweep.load(write_spec(tmp_path, text))
    assert fragment in str(info.value)
    assert str(tmp_path / "sweep.yaml") in str(info.value)


def test_missing_base_is_an_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("grid: {controller.K: [1]}\n")
    with pytest.raises(ConfigError, match="base"):
        sweep.load(path)


def test_outputs_and_memory_default(tmp_path):
    plan = sweep.load(write_spec(tmp_path, SMALL))
    out = sweep.run_sweep(plan, tmp_path / "out", executor="serial")
    folder = out.folder
    assert out.violations == []
    lines = (folder / "summary.csv").read_text().splitlines()
    assert len(lines) == 1 + 16
    header = lines[0].split(",")
    assert header[:8] == ["index", "run_id", "group", "sample", "controller.K",
                          "controller.lambda", "controller.phi", "controller.A"]
    assert "rms_error" in header and "tv_rate_3" in header
    agg = json.loads((folder / "aggregate.json").read_text())
    assert len(agg["groups"]) == 8 and agg["all"]["runs"] == 16
    stats = agg["groups"][0]["metrics"]["rms_error"]
    assert stats["n"] == 2 and stats["min"] <= stats["mean"] <= stats["max"]
    assert stats["worst_run"] in (0, 1)
    # by default only metrics are kept, no time series
    assert not list((folder / "timeseries").iterdir())
    assert (folder / "figures" / "boxplot.png").exists()
    assert not (folder / "figures" / "heatmap.png").exists()  # a zip: not a plain 2-D grid


def test_process_pool_and_serial_give_the_same_summary(tmp_path):
    plan = sweep.load(write_spec(tmp_path, SMALL))
    a = sweep.run_sweep(plan, tmp_path / "serial", executor="serial", plots=False)
    b = sweep.run_sweep(plan, tmp_path / "pool", executor="process", workers=2, plots=False)
    assert (a.folder / "summary.csv").read_bytes() == (b.folder / "summary.csv").read_bytes()
    assert (a.folder / "aggregate.json").read_bytes() == (b.folder / "aggregate.json").read_bytes()


@pytest.mark.slow  # starts Dask clusters
def test_dask_gives_the_same_summary_as_the_process_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    plan = sweep.load(write_spec(tmp_path, SMALL))
    a = sweep.run_sweep(plan, tmp_path / "pool", executor="process", workers=2, plots=False)
    # --executor dask without an address: pumactl starts a LocalCluster on loopback
    b = sweep.run_sweep(plan, tmp_path / "dask", executor="dask", workers=2, plots=False)
    assert (a.folder / "summary.csv").read_bytes() == (b.folder / "summary.csv").read_bytes()
    # --scheduler tcp://...: a cluster that is already running, on loopback
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        c = sweep.run_sweep(plan, tmp_path / "remote", scheduler=cluster.scheduler_address,
                            plots=False)
    assert (a.folder / "summary.csv").read_bytes() == (c.folder / "summary.csv").read_bytes()


def test_existing_folder_needs_resume(tmp_path):
    plan = sweep.load(write_spec(tmp_path, "set: {sim.duration: 0.2}"))
    sweep.run_sweep(plan, tmp_path / "out", executor="serial", plots=False)
    with pytest.raises(PumactlError, match="--resume"):
        sweep.run_sweep(plan, tmp_path / "out", executor="serial")
    again = sweep.run_sweep(plan, tmp_path / "out", executor="serial", resume=True, plots=False)
    assert again.skipped == again.total == 1


@pytest.mark.slow  # three sweep processes, one interrupted
def test_interrupt_then_resume_matches_an_uninterrupted_sweep(tmp_path):
    # the numpy engine keeps each run slow enough (~0.15 s) to interrupt mid-sweep
    spec = write_spec(tmp_path, "set: {sim.duration: 1.0, sim.engine: numpy}\nbatch_size: 1\n"
                                "monte_carlo: {samples: 12, seed: 3, noise: true}\n")
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "pumactl", "sweep", str(spec), "--out", str(out),
           "--executor", "serial", "--no-progress", "--no-plots"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=sigint_default)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if (out / "records.jsonl").exists() and len(recorded_ids(out)) >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    finished = len(recorded_ids(out))
    assert 3 <= finished < 12
    assert not list(out.rglob("*.tmp")) and not (out / "summary.csv").exists()

    res = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert f"({finished} reused" in res.stdout
    straight = subprocess.run([*cmd[:6], str(tmp_path / "straight"), *cmd[7:]], cwd=ROOT,
                              capture_output=True, text=True, timeout=120, check=False)
    assert straight.returncode == 0, straight.stderr
    assert ((out / "summary.csv").read_bytes()
            == (tmp_path / "straight" / "summary.csv").read_bytes())


def test_broken_bounds_and_divergence_fail_the_sweep(tmp_path):
    # K = 1e7 N m: the first sample's kick exceeds the velocity bound
    spec = write_spec(tmp_path, "set: {sim.duration: 0.5}\n"
                                "grid: {controller.K: [30, 1.0e+7]}\n"
                                "bounds: {ss_error: 1.0e-9}\n")
    res = subprocess.run([sys.executable, "-m", "pumactl", "sweep", str(spec), "--out",
                          str(tmp_path / "out"), "--no-progress", "--no-plots",
                          "--executor", "serial"], cwd=ROOT, capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 3, res.stdout + res.stderr
    assert "run 0" in res.stdout and "|ss_error_" in res.stdout
    assert "run 1" in res.stdout and "diverged at t =" in res.stdout
    rows = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert rows[2].split(",")[5] == "diverged"


def test_controller_sweep_keeps_overlays(tmp_path):
    spec = write_spec(tmp_path, """
set: {sim.duration: 0.5}
grid:
  controller:
    - {type: boundary_layer}
    - {type: smc}
    - {type: pd_gravity}
""")
    out = sweep.run_sweep(sweep.load(spec), tmp_path / "out", executor="serial")
    assert len(list((out.folder / "timeseries").glob("*.csv"))) == 3
    assert (out.folder / "figures" / "overlay.png").exists()


def test_every_shipped_sweep_spec_expands():
    for path in sorted((CONFIGS / "sweeps").glob("*.yaml")):
        plan = sweep.load(path)
        assert plan.runs, path
