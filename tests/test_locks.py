"""Output folders are claimed: of two processes exactly one owns a folder.

The races are real, not luck: each process imports pumactl, says it is ready,
and waits on a shared barrier (a file) before it runs the command, so both reach
the folder within a millisecond or so of each other. ``PUMACTL_RACE_TRIALS`` sets
how many trials each race test makes (20 for the figures in the closing note).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pumactl.io import jobs, lock
from pumactl.spec import PumactlError

from .conftest import CONFIGS, ROOT
from .record_log import recorded_ids

TRIALS = int(os.environ.get("PUMACTL_RACE_TRIALS", "2"))

# A pumactl process that waits on a barrier before it runs its command.
_ON_A_BARRIER = """
import sys, time
from pathlib import Path
from pumactl.app import cli
ready, go = Path(sys.argv[1]), Path(sys.argv[2])
ready.touch()
deadline = time.monotonic() + 120
while not go.exists() and time.monotonic() < deadline:
    time.sleep(0.0005)
sys.argv = ["pumactl", *sys.argv[3:]]
cli.main()
"""


def _race(tmp_path: Path, *commands: list[str]) -> list[subprocess.CompletedProcess]:
    """Start one process per command, release them together, return their results."""
    gate = tmp_path / f"gate-{time.monotonic_ns()}"
    gate.mkdir()
    procs = []
    for i, args in enumerate(commands):
        procs.append(subprocess.Popen(
            [sys.executable, "-c", _ON_A_BARRIER, str(gate / f"ready{i}"), str(gate / "go"),
             *map(str, args)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not all(
            (gate / f"ready{i}").exists() for i in range(len(commands))):
        time.sleep(0.01)
    (gate / "go").touch()
    results = []
    for p, args in zip(procs, commands, strict=True):
        out, err = p.communicate(timeout=300)
        results.append(subprocess.CompletedProcess(args, p.returncode, out, err))
    return results


@pytest.mark.slow  # 2 x TRIALS pumactl processes
def test_two_runs_into_one_root_on_a_barrier_lose_nothing(tmp_path):
    root = tmp_path / "R"
    run = ["run", CONFIGS / "step.yaml", "--out", root, "--no-plots",
           "--set", "sim.duration=0.2"]
    for trial in range(TRIALS):
        for res in _race(tmp_path, run, run):
            assert res.returncode == 0, (trial, res.stderr)
    folders = [p for p in root.iterdir() if not p.name.startswith(".")]
    assert len(folders) == 2 * TRIALS, sorted(p.name for p in root.iterdir())
    for folder in folders:  # every one a finished run
        assert json.loads((folder / "run.json").read_text())["status"] == "ok", folder
    assert not list(root.glob(".*")), "a staging folder or lock file was left behind"


def _sweep_spec(tmp_path: Path, seed: int) -> Path:
    path = tmp_path / f"sweep{seed}.yaml"
    path.write_text(f"name: race{seed}\nbase: {CONFIGS / 'step.yaml'}\n"
                    "set: {sim.duration: 0.2, sim.engine: numpy}\n"
                    f"monte_carlo: {{samples: 6, seed: {seed}, noise: true}}\n")
    return path


def _one_refused(results, out: Path) -> subprocess.CompletedProcess:
    """Exactly one winner, the other refused in one line naming ``out``; the winner."""
    codes = sorted(r.returncode for r in results)
    assert codes == [0, 2], [(r.returncode, r.stderr) for r in results]
    loser = next(r for r in results if r.returncode == 2)
    lines = loser.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0], loser.stderr
    assert "in use by pumactl process" in lines[0] or "not empty" in lines[0], lines
    return next(r for r in results if r.returncode == 0)


@pytest.mark.slow  # 2 x TRIALS sweep processes
def test_two_sweeps_with_one_out_on_a_barrier_one_is_refused(tmp_path):
    from pumactl.batch.plan import load

    specs = [_sweep_spec(tmp_path, 1), _sweep_spec(tmp_path, 2)]
    ids = [{r.run_id for r in load(s).runs} for s in specs]
    assert not ids[0] & ids[1]
    for trial in range(TRIALS):
        out = tmp_path / f"out{trial}"
        winner = _one_refused(_race(tmp_path, *[
            ["sweep", s, "--out", out, "--no-plots", "--no-progress", "--executor", "serial"]
            for s in specs]), out)
        mine = ids[[str(s) for s in specs].index(str(winner.args[1]))]
        records = set(recorded_ids(out))
        assert records == mine, "the survivor's folder holds another sweep's records"


@pytest.mark.slow  # 2 x TRIALS tune processes
def test_two_tunes_with_one_out_on_a_barrier_one_is_refused(tmp_path):
    specs = []
    for seed in (1, 2):
        path = tmp_path / f"tune{seed}.yaml"
        path.write_text(
            f"name: race{seed}\nbase: {CONFIGS / 'step.yaml'}\nset: {{sim.duration: 0.3}}\n"
            "parameters: {controller.K: {low: 3, high: 300, scale: log},\n"
            "             controller.phi: {low: 0.01, high: 1.0, scale: log}}\n"
            "objective: {terms: {ss_rms_error: 1.0}}\n"
            "monte_carlo: {samples: 2, seed: 1, noise: true}\n"
            f"optimizer: {{method: cmaes, population: 4, generations: 2, seed: {seed}}}\n"
            "held_out: {samples: 2, seed: 5}\n")
        specs.append(path)
    for trial in range(TRIALS):
        out = tmp_path / f"out{trial}"
        winner = _one_refused(_race(tmp_path, *[
            ["tune", s, "--out", out, "--no-plots"] for s in specs]), out)
        resolved = (out / "tune.resolved.yaml").read_text()
        assert f"name: race{specs.index(Path(winner.args[1])) + 1}" in resolved
        assert (out / "TUNE.md").is_file() and (out / "best.yaml").is_file()


def test_a_second_resumer_is_refused_naming_the_holder(tmp_path, cli):
    spec = _sweep_spec(tmp_path, 3)
    out = tmp_path / "s"
    assert cli("sweep", spec, "--out", out, "--no-plots", "--no-progress",
               "--executor", "serial").returncode == 0
    # another process holds the folder: this test process, as far as the child can tell
    assert lock.try_acquire(out)
    try:
        res = subprocess.run([sys.executable, "-m", "pumactl", "sweep", str(spec), "--out",
                              str(out), "--resume", "--no-progress"], cwd=ROOT,
                             capture_output=True, text=True, timeout=300, check=False)
    finally:
        lock.release(out)
    assert res.returncode == 2, res.stderr
    assert f"in use by pumactl process {os.getpid()}" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


def _hold_in_another_process(folder: Path) -> subprocess.Popen:
    """A process that claims ``folder`` and sleeps; returned once it holds the claim."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom pumactl.io import lock\n"
         f"assert lock.try_acquire({str(folder)!r})\nprint('held', flush=True)\n"
         "time.sleep(600)"], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    return holder


def test_a_lock_left_by_a_killed_process_is_taken_over(tmp_path):
    folder = tmp_path / "f"
    holder = _hold_in_another_process(folder)
    assert not lock.try_acquire(folder)             # alive: refused
    assert lock.holder(folder) == holder.pid
    with pytest.raises(PumactlError, match=f"in use by pumactl process {holder.pid}"):
        jobs.claim(folder)
    holder.send_signal(signal.SIGKILL)
    holder.wait(timeout=30)
    assert lock.lock_path(folder).exists()          # the file is left behind ...
    assert jobs.claim(folder) == folder             # ... and taken over
    jobs.release(folder)
    assert not lock.lock_path(folder).exists()


def test_a_same_second_default_name_moves_to_the_next_suffix(tmp_path):
    holder = _hold_in_another_process(tmp_path / "runs" / "stamp-x")
    try:
        assert jobs.claim_new(tmp_path / "runs", "stamp-x").name == "stamp-x-2"
        jobs.release(tmp_path / "runs" / "stamp-x-2")
    finally:
        holder.kill()
        holder.wait(timeout=30)


@pytest.mark.parametrize("command", ["sweep", "run"])
def test_a_dangling_link_as_out_is_named_as_such(tmp_path, cli, command):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    args = (_sweep_spec(tmp_path, 4), "--no-progress") if command == "sweep" else \
        (CONFIGS / "step.yaml", "--no-plots")
    res = cli(command, *args, "--out", link)
    assert res.returncode == 2 and "dangling symbolic link" in res.stderr, res.stderr


def test_a_lock_taken_but_not_yet_named_is_refused_naming_its_holder(tmp_path):
    """A holder locks, then writes its PID: a refusal in between must still name it
    (a race two sweeps on one --out once lost, 'names no pumactl process')."""
    import fcntl
    import threading

    folder = tmp_path / "out"
    path = lock.lock_path(folder)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # locked, its PID not written yet
    writer = threading.Timer(0.05, lambda: os.write(fd, b"424242\n"))
    writer.start()
    try:
        with pytest.raises(lock.FolderInUse, match="in use by pumactl process 424242"):
            lock.acquire(folder)
    finally:
        writer.join()
        os.close(fd)
    lock.acquire(folder)  # the holder gone (its flock with it): claimed
    lock.release(folder)
