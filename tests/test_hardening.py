"""Hostile and careless input (issue 11): each case is one line, exit 2, nothing written.

The cases here are the ones the output-folder policy and the input limits already
cover; the fault-injection cases (full disk, signals, resume) are still to come.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pumactl import spec
from pumactl.spec.yamlio import MAX_FILE_BYTES

from .conftest import CONFIGS, ROOT, run_in_process, sigint_default
from .record_log import as_legacy, recorded_ids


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
def test_bad_documents_are_one_line_and_write_nothing(cli, tmp_path, text, fragments):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    for command in (["validate", path], ["run", path, "--out", out]):
        one_line_exit_2(cli(*command), str(path), *fragments)
    assert not out.exists()


def test_a_huge_file_is_refused_before_it_is_parsed(cli, tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("#" * (MAX_FILE_BYTES + 1))
    one_line_exit_2(cli("validate", path), "MiB; a config file is at most 10 MiB")


@pytest.mark.parametrize(("body", "fragments"), [
    (f"grid: {{controller.K: [{THOUSAND}], controller.phi: [{THOUSAND}]}}",
     ["max_runs: the spec expands to 1,000,000 runs"]),
    ("monte_carlo: {samples: 1000000000000}", ["1,000,000,000,000 runs"]),
    ("keep_series: [0, 5]", ["keep_series: run indices [5] are outside 0..0"]),
    ("monte_carlo: {samples: 2, q0: {low: [1, 0, 0], high: [0, 0, 0]}}",
     ["monte_carlo.q0.low: is above high on joint(s) [1]"]),
    ("monte_carlo: {plant: true, plant_fraction: 5}", ["monte_carlo.plant_fraction"]),
    ("monte_carlo: {seed: -1}", ["monte_carlo.seed: must be zero or positive"]),
])
def test_sweeps_are_bounded_before_anything_runs(cli, tmp_path, body, fragments):
    path = tmp_path / "sweep.yaml"
    path.write_text(f"base: {CONFIGS / 'step.yaml'}\n{body}\n")
    out = tmp_path / "out"
    one_line_exit_2(cli("validate", path), *fragments)
    one_line_exit_2(cli("sweep", path, "--out", out, "--no-progress"), *fragments)
    assert not out.exists()


@pytest.mark.parametrize("command", [
    ["sweep", CONFIGS / "sweeps" / "ci.yaml", "--no-progress"],
    ["reproduce", "--quick"],
])
def test_out_pointing_at_a_file_is_one_line(cli, tmp_path, command):
    target = tmp_path / "a-file"
    target.write_text("mine")
    one_line_exit_2(cli(*command, "--out", target), "exists and is not a folder")
    assert target.read_text() == "mine"


def test_hdl_report_on_a_bad_manifest_is_one_line(cli, tmp_path):
    (tmp_path / "manifest.json").write_text("{bad")
    one_line_exit_2(cli("hdl-report", tmp_path, "--no-synth"), "not a readable export")
    (tmp_path / "manifest.json").write_text('{"a": 1}')
    one_line_exit_2(cli("hdl-report", tmp_path, "--no-synth"), "missing config_hash")


def test_hdl_explore_on_a_non_fpga_config_writes_nothing(cli, tmp_path):
    out = tmp_path / "explore"
    one_line_exit_2(cli("hdl-explore", CONFIGS / "step.yaml", "--out", out, "--quick"),
                    "controller.type: the FPGA design is the model-free fuzzy SMC")
    assert not out.exists()


def test_a_long_name_is_shortened_not_fatal(cli, tmp_path):
    path = tmp_path / "long.yaml"
    path.write_text(f"name: {'x' * 300}\nsim: {{duration: 0.05}}\n")
    res = cli("run", path, "--out", tmp_path / "out", "--no-plots")
    assert res.returncode == 0, res.stderr
    (folder,) = (tmp_path / "out").iterdir()
    assert len(folder.name) < 130


def test_duplicate_keys_in_a_set_value_are_refused():
    with pytest.raises(spec.ConfigError, match="duplicate key"):
        spec.parse_override("controller={K: 1, K: 2}", "f.yaml")


# --- --resume trusts nothing -----------------------------------------------------------
def _sweep_spec(tmp_path, extra: str = "") -> object:
    path = tmp_path / "sweep.yaml"
    path.write_text(f"name: trust\nbase: {CONFIGS / 'step.yaml'}\nset: {{sim.duration: 0.05}}\n"
                    f"monte_carlo: {{samples: 4, seed: 2, noise: true}}\n{extra}")
    return path


def _sweep(spec_path, out, *extra):
    return run_in_process("sweep", spec_path, "--out", out, "--executor", "serial", "--no-plots",
                   "--no-progress", *extra)


def test_resume_refuses_a_different_or_foreign_folder(tmp_path):
    out = tmp_path / "out"
    assert _sweep(_sweep_spec(tmp_path), out).returncode == 0
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    changed = _sweep_spec(tmp_path, "keep_series: all\n")
    one_line_exit_2(_sweep(changed, out, "--resume"), "holds a different sweep")
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "summary.csv").write_text("my own table\n")
    one_line_exit_2(_sweep(_sweep_spec(tmp_path), foreign, "--resume"),
                    "not a pumactl sweep folder")
    assert (foreign / "summary.csv").read_text() == "my own table\n"


def test_resume_reruns_broken_records_and_missing_time_series(tmp_path):
    spec_path = _sweep_spec(tmp_path, "keep_series: all\n")
    straight, out = tmp_path / "straight", tmp_path / "out"
    assert _sweep(spec_path, straight).returncode == 0
    assert _sweep(spec_path, out).returncode == 0
    records = as_legacy(out)   # an older pumactl's folder: one record file per run
    records[0].write_text("")                                   # empty
    records[1].write_text(records[1].read_text()[:40])          # truncated
    records[2].write_text('{"run_id": "someone-else", "status": "ok", "metrics": {}}')
    series = sorted((out / "timeseries").glob("*.csv"))[3]
    series.unlink()                                             # a kept series lost
    (out / "summary.csv").unlink()
    res = _sweep(spec_path, out, "--resume")
    assert res.returncode == 0, res.stderr
    assert "(0 reused" in res.stdout  # all four were broken in some way
    for name in ("summary.csv", "aggregate.json"):
        assert (out / name).read_bytes() == (straight / name).read_bytes(), name
    assert series.exists()


# --- kill and signals ------------------------------------------------------------------
def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (workers, the resource tracker), from /proc."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = {int(x) for x in (task / "children").read_text().split()}
            except OSError:
                continue
            todo.extend(kids - out)
            out |= kids
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its parent's bookkeeping is left


def _kill_and_resume(tmp_path, trial: int, sig: int, *, wait_for_a_run: bool = False) -> str:
    """Kill a sweep at a random moment, check no process outlives it, resume it, and
    compare with an uninterrupted sweep; return how far it had got.

    ``wait_for_a_run`` kills only once a first run is saved (an interrupted sweep with
    nothing saved removes its new folder, so there would be nothing to resume)."""
    import random
    import signal
    import time

    spec_path = tmp_path / "sweep.yaml"
    spec_path.write_text(f"name: kill\nbase: {CONFIGS / 'step_noise.yaml'}\n"
                         "set: {sim.duration: 1.0, sim.engine: numpy}\nbatch_size: 1\n"
                         "monte_carlo: {samples: 16, seed: 4, noise: true}\n")
    out, straight = tmp_path / f"out{trial}", tmp_path / "straight"
    cmd = [sys.executable, "-m", "pumactl", "sweep", str(spec_path), "--workers", "2",
           "--no-plots", "--no-progress"]
    if not straight.exists():
        assert subprocess.run([*cmd, "--out", str(straight)], cwd=ROOT, capture_output=True,
                              timeout=300, check=False).returncode == 0
    proc = subprocess.Popen([*cmd, "--out", str(out)], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    # wait for the sweep to have begun (its folder stamped), not for a clock: under load
    # the interpreter alone can take seconds to start; then kill at a random point
    begun = time.monotonic() + 120
    marker = "records.jsonl" if wait_for_a_run else "sweep.resolved.yaml"
    while time.monotonic() < begun and proc.poll() is None and not any(out.glob(marker)):
        time.sleep(0.05)
    time.sleep(random.Random(trial).uniform(0.0, 1.0) if wait_for_a_run
               else random.Random(trial).uniform(0.5, 4.0))
    kids = _children(proc.pid)
    proc.send_signal(sig)
    proc.wait(timeout=30)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    assert not [k for k in kids if _alive(k)], f"orphans 5 s after the kill (trial {trial})"
    said = proc.stderr.read() if proc.stderr else ""
    if not (out / "sweep.resolved.yaml").exists():  # killed before a run was saved
        print(f"trial {trial}: killed before a run was saved; the sweep said:", said)
        if sig != signal.SIGKILL:  # a caught signal must not claim runs were kept
            assert "nothing was written" in said, said
        return "before"
    done = len(recorded_ids(out))
    stage = "after" if (out / "summary.csv").exists() else f"partial {done}"
    res = subprocess.run([*cmd, "--out", str(out), "--resume"], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=False)
    assert res.returncode == 0, res.stderr
    for name in ("summary.csv", "aggregate.json"):
        assert (out / name).read_bytes() == (straight / name).read_bytes(), (trial, name)
    return stage


@pytest.mark.slow  # a sweep process and its pool, killed, then resumed
def test_sigterm_mid_sweep_stops_workers_and_resume_completes(tmp_path):
    import signal

    assert _kill_and_resume(tmp_path, 0, signal.SIGTERM, wait_for_a_run=True) != "before"


@pytest.mark.slow  # 3 sweeps killed at random points, each resumed
def test_sigkill_at_random_points_then_resume_is_byte_identical(tmp_path):
    import signal

    # the first kill at any moment from the folder's creation on (it may come before a
    # run is saved); the others at a random moment once a run is saved, so that they
    # land mid-sweep whatever the machine's speed
    stages = [_kill_and_resume(tmp_path, trial, signal.SIGKILL, wait_for_a_run=trial > 0)
              for trial in range(3)]
    assert sum(s.startswith("partial") for s in stages) >= 2, stages


def test_batches_are_cut_to_the_memory_budget(cli, tmp_path):
    # issue 11: 8 runs of 60 s at 50 kHz passed validate, then died as one batch
    from pumactl.batch import limits
    from pumactl.batch.execute import chunks
    from pumactl.batch.plan import load

    path = tmp_path / "mem.yaml"
    path.write_text(f"base: {CONFIGS / 'step.yaml'}\n"
                    "set: {sim.duration: 60, controller.rate: 50000}\n"
                    "monte_carlo: {samples: 8, seed: 1, noise: true}\n")
    plan = load(path)
    budget = plan.runs[0].scenario.sim.max_memory_mb
    peak = limits.run_peak_mib(plan.runs[0].scenario)
    parts = chunks(plan.runs, batch_size=64, workers=1)
    assert sum(len(p) for p in parts) == 8
    assert all(len(p) * peak <= budget for p in parts) and len(parts) == 8
    res = cli("validate", path)
    assert res.returncode == 0 and "largest 1 runs" in res.stdout
    path.write_text(f"base: {CONFIGS / 'step.yaml'}\nset: {{sim.duration: 600, "
                    "controller.rate: 50000}\n")
    one_line_exit_2(cli("validate", path), "MiB at its peak", "sim.max_memory_mb")


@pytest.mark.parametrize(("args", "fragment"), [
    (["hdl-explore", "--budget", "-1"], "Invalid value for '--budget'"),
    (["export-vhdl", "--vectors", "100000000"], "Invalid value for '--vectors'"),
    (["run"], "Missing argument 'CONFIG'"),
    (["nonsense"], "No such command 'nonsense'"),
    (["run", CONFIGS / "step.yaml", "--bogus"], "No such option: --bogus"),
    (["sweep", CONFIGS / "sweeps" / "ci.yaml", "--workers", "0"], "Invalid value for '--workers'"),
])
def test_usage_errors_are_one_line_too(cli, args, fragment):
    one_line_exit_2(cli(*args), fragment)


def test_a_run_whose_output_root_vanishes_is_not_presented_complete(tmp_path, monkeypatch):
    # issue 11: deleting results/ while `run` wrote gave exit 0 and a "complete" folder
    # holding only run.json and figures/ (drawing the figures recreated the folder)
    import shutil

    from pumactl.batch import runner
    from pumactl.io import figures, runs

    outcome = runner.run_scenario(spec.from_dict({"sim": {"duration": 0.1}}))
    root = tmp_path / "results"
    real = figures.write_figures

    def vanish_then_draw(result, folder, title):
        shutil.rmtree(root)  # the user deletes the output root mid-run
        real(result, folder, title=title)

    monkeypatch.setattr(figures, "write_figures", vanish_then_draw)
    with pytest.raises(spec.PumactlError, match="changed while it was written"):
        runs.write_run(outcome, root, command=[], wall_time=lambda: 0.0, plots=True)
    assert not root.exists() or not any(root.iterdir())  # the half folder is gone too


# --- a full disk, a read-only disk -----------------------------------------------------
def _no_debris(root) -> None:
    """Nothing half-written: no temporary file, no empty file, every JSON parses."""
    import json

    for p in root.rglob("*"):
        assert not p.name.endswith(".tmp") and not p.name.startswith(".tmp"), p
        if p.is_file():
            assert p.stat().st_size > 0, f"empty {p}"
            if p.suffix == ".json":
                json.loads(p.read_text())


# the whole sweep needs about 148 KiB (its records one log, no longer a file each); its
# records alone, the disk check's estimate, 31 KiB: a disk below the estimate is refused
# before the sweep runs, one above it fails when full
@pytest.mark.parametrize("kib, said", [(8, "the sweep would write about 30.5 KiB"),
                                       (64, "No space left on device"),
                                       (120, "No space left on device")])
def test_a_sweep_on_a_full_disk_is_one_line_and_leaves_only_whole_files(cli, small_disk, kib,
                                                                         said):
    disk = small_disk(kib)
    res = cli("sweep", CONFIGS / "sweeps" / "ci.yaml", "--out", disk / "sweep",
                  "--executor", "serial", "--no-progress")
    one_line_exit_2(res, said)
    _no_debris(disk)


@pytest.mark.parametrize("command", [
    ["run", CONFIGS / "step.yaml", "--set", "sim.duration=2"],
    ["reproduce", "--quick", "--executor", "serial"],
])
def test_run_and_reproduce_on_a_full_disk(cli, small_disk, command):
    disk = small_disk(48)
    res = cli(*command, "--out", disk / "out")
    errors = [line for line in res.stderr.splitlines() if line.startswith("error: ")]
    assert res.returncode == 2 and len(errors) == 1, res.stderr  # reproduce also reports progress
    assert "No space left on device" in errors[0] and "Traceback" not in res.stderr
    _no_debris(disk)
    if command[0] == "run":  # the output root is the user's; no run folder appears in it
        assert not any((disk / "out").iterdir())


@pytest.mark.parametrize("command", [
    ["run", CONFIGS / "step.yaml", "--set", "sim.duration=0.2"],
    ["sweep", CONFIGS / "sweeps" / "ci.yaml", "--no-progress"],
    ["reproduce", "--quick"],
    ["configs", "copy"],
])
def test_a_read_only_output_root_is_one_line(cli, small_disk, command):
    disk = small_disk(64, read_only=True)
    target = ["--out", disk / "out"] if command[0] != "configs" else [disk / "out"]
    res = cli(*command, *target)
    one_line_exit_2(res)
    assert any(w in res.stderr for w in ("Read-only file system", "not writable")), res.stderr


def test_an_unreachable_scheduler_fails_at_once_and_writes_nothing(cli, tmp_path):
    import time

    start = time.monotonic()
    res = cli("sweep", CONFIGS / "sweeps" / "ci.yaml", "--scheduler", "tcp://127.0.0.1:9",
                  "--out", tmp_path / "out", "--no-progress")
    one_line_exit_2(res, "cannot reach the Dask scheduler")
    assert time.monotonic() - start < 15 and not (tmp_path / "out").exists()


def test_sigint_to_the_main_process_alone_stops_the_sweep_quickly(tmp_path):
    import signal
    import time

    spec_path = tmp_path / "s.yaml"
    spec_path.write_text(f"name: int\nbase: {CONFIGS / 'step_noise.yaml'}\n"
                         "set: {sim.duration: 1.0, sim.engine: numpy}\nbatch_size: 1\n"
                         "monte_carlo: {samples: 16, seed: 4, noise: true}\n")
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "pumactl", "sweep", str(spec_path), "--out",
                             str(out), "--workers", "2", "--no-plots", "--no-progress"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, preexec_fn=sigint_default)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(recorded_ids(out)) < 2:
        time.sleep(0.05)
    start = time.monotonic()
    proc.send_signal(signal.SIGINT)  # the main process only, not its group
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "--resume" in err and "Traceback" not in err
    assert time.monotonic() - start < 3, "the workers must stop, not finish their chunks"


@pytest.mark.slow  # a MyHDL conversion
def test_export_on_a_full_disk_leaves_no_folder(cli, small_disk):
    disk = small_disk(96)
    res = cli("export-vhdl", "--out", disk / "fpga", "--set", "controller.estimators=[]",
                  "--vectors", "50", "--no-synth", "--no-check")
    errors = [line for line in res.stderr.splitlines() if line.startswith("error: ")]
    assert res.returncode == 2 and len(errors) == 1, res.stderr
    assert "No space left on device" in errors[0] and "Traceback" not in res.stderr
    assert not (disk / "fpga").exists()
    _no_debris(disk)


def test_a_diverged_run_that_cannot_be_written_exits_3(cli, small_disk):
    disk = small_disk(8)
    path = disk.parent / "wild.yaml"
    path.write_text("controller: {type: smc, K: 1.0e6}\nsim: {duration: 0.5}\n")
    res = cli("run", path, "--out", disk / "out", "--no-plots")
    assert res.returncode == 3, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "diverged at t" in lines[0]
    _no_debris(disk)


# --- FIFOs in a folder being resumed ------------------------------------------------------
@pytest.fixture
def alarm():
    """Fail, rather than hang, if a read blocks: SIGALRM after ``seconds``."""
    import signal

    def hung(*_):
        raise TimeoutError("blocked on a read")

    previous = signal.signal(signal.SIGALRM, hung)
    yield lambda seconds: signal.alarm(seconds)
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def test_a_fifo_is_never_read(tmp_path, alarm):
    import os

    from pumactl.io.files import read_regular_text

    os.mkfifo(tmp_path / "f")
    alarm(10)
    with pytest.raises(spec.PumactlError, match="is not a regular file"):
        read_regular_text(tmp_path / "f")


def test_fifos_in_a_sweep_being_resumed(cli, tmp_path, alarm):
    import os

    spec_path = tmp_path / "s.yaml"
    spec_path.write_text(f"base: {CONFIGS / 'step.yaml'}\n"
                         "set: {sim.duration: 0.2, sim.engine: numpy}\n"
                         "monte_carlo: {samples: 3, seed: 1, noise: true}\n")
    out = tmp_path / "out"
    args = ("sweep", spec_path, "--out", out, "--no-plots", "--no-progress",
            "--executor", "serial")
    assert cli(*args).returncode == 0
    log = out / "records.jsonl"
    log.unlink()
    os.mkfifo(log)  # the record log a FIFO: nothing in it trusted, every run run again
    alarm(120)
    res = cli(*args, "--resume")
    assert res.returncode == 0 and "(0 reused" in res.stdout, res.stderr
    assert log.is_file() and len(recorded_ids(out)) == 3
    record = as_legacy(out)[0]   # an older pumactl's record files, one of them a FIFO
    record.unlink()
    os.mkfifo(record)
    res = cli(*args, "--resume")
    assert res.returncode == 0 and "(2 reused" in res.stdout, res.stderr
    (out / "sweep.resolved.yaml").unlink()
    os.mkfifo(out / "sweep.resolved.yaml")
    res = cli(*args, "--resume")
    assert res.returncode == 2 and "is not a regular file" in res.stderr, res.stderr


def test_a_fifo_checkpoint_is_refused(cli, tmp_path, alarm):
    import os

    from .test_tune import write_spec

    spec_path = write_spec(tmp_path)
    out = tmp_path / "t"
    assert cli("tune", spec_path, "--out", out, "--no-plots").returncode == 0
    (out / "checkpoint.jsonl").unlink()
    os.mkfifo(out / "checkpoint.jsonl")
    alarm(60)
    res = cli("tune", spec_path, "--out", out, "--no-plots", "--resume")
    assert res.returncode == 2 and "checkpoint.jsonl: is not a regular file" in res.stderr, \
        res.stderr


def test_configs_copy_on_a_full_disk_writes_nothing(cli, small_disk):
    disk = small_disk(16)  # the shipped configs take about 30 KB
    res = cli("configs", "copy", disk / "mine")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot copy" in lines[0] and ".yaml" in lines[0], lines
    assert "No space left on device" in lines[0] and "nothing was written" in lines[0]
    assert not (disk / "mine").exists() and not list(disk.iterdir()), list(disk.iterdir())


def test_configs_copy_refuses_the_installed_package(cli):
    from pumactl.spec import shipped

    target = shipped.root() / "copied"
    res = cli("configs", "copy", target)
    assert res.returncode == 2 and "inside the installed package" in res.stderr, res.stderr
    assert not target.exists()
