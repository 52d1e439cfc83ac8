"""A sweep on a Dask cluster of real processes, started as a user starts them (``dask
scheduler`` and two ``dask worker``), on loopback: a worker killed mid-sweep is survived
with nothing lost or counted twice, and a client killed mid-sweep resumes to the same
``summary.csv`` and ``aggregate.json`` bytes as a sweep that ran straight through."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .record_log import record_lines

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
RUNS = 48

pytestmark = pytest.mark.slow  # a scheduler, two workers and several sweeps


def _dask() -> str:
    found = shutil.which("dask") or shutil.which("dask", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip("the dask command is not installed (pip install 'pumactl[dask]')")
    return found


def _wait(condition, seconds: float, what: str) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {seconds:g} s")
        time.sleep(0.05)


class Cluster:
    """A scheduler and two single-threaded workers without nannies (a killed worker
    stays dead, so the sweep must do without it)."""

    def __init__(self, folder: Path) -> None:
        dask = _dask()
        file = folder / "scheduler.json"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(file)], **quiet)
        _wait(lambda: file.exists() and file.stat().st_size > 0, 60, "the scheduler's file")
        time.sleep(0.2)
        self.address = json.loads(file.read_text())["address"]
        self.workers = [subprocess.Popen(
            [dask, "worker", self.address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--memory-limit", "0"], **quiet) for _ in range(2)]
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)

    def close(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            if proc.poll() is None:
                proc.terminate()
        for proc in [*self.workers, self.scheduler]:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"))
    yield c
    c.close()


@pytest.fixture(scope="module")
def sweep_spec(tmp_path_factory):
    """48 runs in chunks of 2 (two dozen tasks), each long enough that a kill lands while
    tasks are in flight; and the same sweep run straight through on the process pool."""
    folder = tmp_path_factory.mktemp("spec")
    spec = folder / "mc.yaml"
    spec.write_text(f"name: mc\nbase: {CONFIGS / 'step_noise.yaml'}\n"
                    "set: {sim.duration: 2.0}\nbatch_size: 2\n"
                    f"monte_carlo: {{samples: {RUNS}, seed: 9, plant: true, noise: true}}\n")
    straight = folder / "straight"
    res = subprocess.run(_sweep(spec, straight, "--executor", "process"), cwd=ROOT,
                         capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    return spec, straight


def _sweep(spec: Path, out: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "pumactl", "sweep", str(spec), "--out", str(out),
            "--no-plots", "--no-progress", *args]


def _chunks(out: Path) -> int:
    log = out / "records.jsonl"
    return log.read_bytes().count(b'{"chunk":') if log.exists() else 0


def _same_tables(out: Path, straight: Path) -> None:
    for name in ("summary.csv", "aggregate.json"):
        assert (out / name).read_bytes() == (straight / name).read_bytes(), name


def test_a_worker_killed_mid_sweep_is_survived_with_nothing_lost_or_twice(
        cluster, sweep_spec, tmp_path):
    spec, straight = sweep_spec
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep(spec, out, "--scheduler", cluster.address), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _wait(lambda: _chunks(out) >= 2 or proc.poll() is not None, 300, "two chunks")
    assert proc.poll() is None, "the sweep ended before the worker could be killed"
    victim = cluster.workers[0]
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=30)
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    assert _chunks(out) == RUNS // 2  # every chunk once: the killed worker's redone, not added
    ids = [json.loads(line)["run_id"] for line in record_lines(out)]
    assert len(ids) == RUNS and len(set(ids)) == RUNS  # each run once: none lost, none twice
    _same_tables(out, straight)


def _kill_client_and_resume(cluster, spec, straight, out, trial) -> str:
    """One sweep on the cluster SIGKILLed at a random point, then resumed: where the kill
    landed ("mid-log": chunks still to come; "tail": every chunk logged, the tables not
    yet written)."""
    import random

    draw = random.Random(f"dask-client-kill-{trial}")
    after, delay = draw.randint(1, RUNS // 2 - 3), draw.uniform(0.0, 0.1)
    assert any(w.poll() is None for w in cluster.workers), "no worker left"
    proc = subprocess.Popen(_sweep(spec, out, "--scheduler", cluster.address), cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait(lambda: _chunks(out) >= after or proc.poll() is not None, 300, f"{after} chunks")
    time.sleep(delay)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    kept = _chunks(out)
    assert after <= kept <= RUNS // 2, (after, kept)
    res = subprocess.run(_sweep(spec, out, "--scheduler", cluster.address, "--resume"),
                         cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr
    _same_tables(out, straight)
    ids = [json.loads(line)["run_id"] for line in record_lines(out)]
    assert sorted(set(ids)) == sorted(ids) and len(ids) == RUNS
    return "mid-log" if kept < RUNS // 2 else "tail"


def test_the_client_killed_at_random_points_resumes_to_the_same_bytes(
        cluster, sweep_spec, tmp_path):
    """SIGKILL to the client three times, each once a random number of chunks (1 to all
    but three) is in the log and after a random delay of up to 0.1 s, so that it may land
    while a chunk is written, tasks are in flight or the tables are being written.
    ``--resume`` on the same cluster keeps the chunks the log verifies, redoes the rest
    and gives the straight sweep's bytes, every run recorded once."""
    spec, straight = sweep_spec
    landed = [_kill_client_and_resume(cluster, spec, straight, tmp_path / f"out{trial}", trial)
              for trial in range(3)]
    assert landed.count("mid-log") >= 2, landed  # most kills land mid-sweep, not in its tail
