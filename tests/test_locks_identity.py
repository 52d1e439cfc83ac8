"""Claims by identity: a link to a folder is the folder; a writable folder in a read-only
parent (a container's volume) can be claimed and written; a lock file that is a link or
a FIFO is stale; a lock held by another program is not blamed on a pumactl PID; a
staging folder left by a killed process is removed by the next command."""

from __future__ import annotations

import fcntl
import os
import shlex
import signal
import subprocess
import sys
import textwrap

import pytest

from pumactl.io import files, jobs, lock
from pumactl.spec import PumactlError

from .conftest import ROOT
from .test_cache_states import namespaces  # noqa: F401 - the fixture
from .test_locks import _hold_in_another_process


@pytest.fixture(autouse=True)
def _no_claims_left():
    yield
    lock.release_all()


def test_a_link_to_a_claimed_folder_is_the_same_claim(tmp_path):
    real = tmp_path / "sweep"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    holder = _hold_in_another_process(real)
    try:
        assert lock.lock_path(link) == lock.lock_path(real)
        assert not lock.try_acquire(link)
        with pytest.raises(PumactlError, match=f"pumactl process {holder.pid}"):
            jobs.claim(link)
    finally:
        holder.kill()
        holder.wait(timeout=30)


@pytest.mark.parametrize("kind", ["dangling link", "fifo"])
def test_a_lock_file_that_is_not_a_regular_file_is_stale(tmp_path, capsys, kind):
    folder = tmp_path / "out"
    path = lock.lock_path(folder)
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to(tmp_path / "nowhere")
    assert jobs.claim(folder) == folder
    err = capsys.readouterr().err
    assert f"{path} was {'a FIFO' if kind == 'fifo' else 'a symbolic link'}" in err
    assert "removed as stale" in err
    jobs.release(folder)


def test_a_lock_held_by_another_program_is_not_blamed_on_a_pid(tmp_path):
    folder = tmp_path / "out"
    path = lock.lock_path(folder)
    fd = os.open(path, os.O_RDWR | os.O_CREAT)
    os.write(fd, b"-5\n")
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with pytest.raises(PumactlError) as caught:
            jobs.claim(folder)
        assert "process -5" not in str(caught.value)
        assert "names no pumactl process" in str(caught.value)
    finally:
        os.close(fd)


STAGE = textwrap.dedent("""\
    import sys, time
    from pathlib import Path
    from pumactl.io import files
    with files.staged_folder(Path(sys.argv[1])) as tmp:
        (tmp / "half.txt").write_text("half")
        print("staging", flush=True)
        time.sleep(600)
    """)


def test_a_stage_left_by_a_killed_process_is_removed_by_the_next(tmp_path, capsys):
    proc = subprocess.Popen([sys.executable, "-c", STAGE, str(tmp_path / "export")],
                            cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "staging"
    stages = list(tmp_path.glob(".tmp-export-*"))
    assert len(stages) == 1
    # a live stage is left alone
    assert files.remove_abandoned_stages(tmp_path) == [] and stages[0].exists()
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    with files.staged_folder(tmp_path / "next") as tmp:
        (tmp / "a").write_text("a")
    assert not stages[0].exists() and (tmp_path / "next" / "a").is_file()
    assert f"removed {stages[0]}" in capsys.readouterr().err


def test_a_run_into_a_writable_folder_of_a_read_only_parent(tmp_path, namespaces):  # noqa: F811
    """``docker run -v $PWD/out:/data/out`` with ``/data`` read-only: the volume is
    writable, its parent is not. ``run``, ``sweep`` and ``export-vhdl`` claim it and
    write into it."""
    parent = tmp_path / "data"
    volume = parent / "out"
    volume.mkdir(parents=True)
    sweep_volume, export_volume = parent / "sweep", parent / "export"
    sweep_volume.mkdir()
    export_volume.mkdir()
    py = shlex.quote(sys.executable)
    run = (f"{py} -m pumactl run configs/step_noise.yaml --set sim.duration=0.05 "
           f"--no-plots --out {volume}")
    sweep = (f"{py} -m pumactl sweep configs/sweeps/ci.yaml --out {sweep_volume} "
             "--no-progress --no-plots --executor serial")
    export = (f"{py} -m pumactl export-vhdl configs/fpga_smc.yaml --out {export_volume} "
              "--no-synth --no-check --vectors 4")
    script = (f"mount --bind {parent} {parent} && mount --bind {volume} {volume} && "
              f"mount --bind {sweep_volume} {sweep_volume} && "
              f"mount --bind {export_volume} {export_volume} && "
              f"mount -o remount,bind,ro {parent} && ! touch {parent}/x 2>/dev/null && "
              f"{run} && {sweep} && {export}")
    res = subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert len(list(volume.glob("*/run.json"))) == 1  # run makes its folder in the volume
    assert (sweep_volume / "summary.csv").is_file()
    assert (export_volume / "manifest.json").is_file()  # the export is the volume itself
    leftovers = [p.name for p in [*volume.iterdir(), *sweep_volume.iterdir(),
                                  *export_volume.iterdir()] if p.name.startswith(".")]
    assert leftovers == [], leftovers  # no lock, no stage left inside
