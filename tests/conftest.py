"""Shared fixtures and helpers for the test suite.

Two ways to run the command line, with one interface (a ``CompletedProcess``:
``returncode``, ``stdout``, ``stderr``):

- ``cli(*args)`` runs ``pumactl ARGS`` in this process, through the same ``main()`` as
  the console script: for bad input, messages and exit codes (no interpreter start-up);
- ``pumactl(*args)`` starts a real process, with a timeout: for what only a process
  shows (signals, the installed entry point, a fresh import, a plugin hidden from it).
"""

from __future__ import annotations

import contextlib
import io
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from pumactl.plant import Puma560

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
TIMEOUT = 300  # s: a CLI process that takes longer is stuck, not slow


def sigint_default() -> None:
    """``preexec_fn`` for a child the test will send SIGINT: its own disposition, not the
    one inherited (a shell starts background jobs, ``nohup`` and some CI runners start
    everything, with SIGINT ignored; Python then installs no KeyboardInterrupt handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_pumactl(*args, cwd=ROOT, timeout: float = TIMEOUT, env=None,
                **popen) -> subprocess.CompletedProcess:
    """``python -m pumactl ARGS`` as a process; ``TimeoutExpired`` after ``timeout`` s."""
    return subprocess.run([sys.executable, "-m", "pumactl", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False,
                          env=env, **popen)


def run_in_process(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    """``pumactl ARGS`` in this process, through the console script's ``main()``."""
    from pumactl.app import cli

    out, err = io.StringIO(), io.StringIO()
    argv, here = sys.argv, Path.cwd()
    term, show = signal.getsignal(signal.SIGTERM), warnings.showwarning
    sys.argv = ["pumactl", *map(str, args)]
    code = 0
    try:
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                warnings.catch_warnings():
            warnings.simplefilter("default")
            cli.main()
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
    finally:
        sys.argv = argv
        os.chdir(here)
        signal.signal(signal.SIGTERM, term)
        warnings.showwarning = show
    return subprocess.CompletedProcess(["pumactl", *map(str, args)], code, out.getvalue(),
                                       err.getvalue())


@pytest.fixture
def pumactl():
    """``pumactl(*args, cwd=ROOT, timeout=300)``: the CLI as a real process."""
    return run_pumactl


@pytest.fixture
def cli():
    """``cli(*args, cwd=ROOT)``: the CLI in this process (bad input, messages, exit codes)."""
    return run_in_process


@pytest.fixture
def plant() -> Puma560:
    return Puma560()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random configurations over the full circle, and velocities up to 3 rad/s."""
    return rng.uniform(-np.pi, np.pi, (n, 3)), rng.uniform(-3, 3, (n, 3))


def require_ghdl() -> None:
    """Skip without GHDL, except in CI (PUMACTL_REQUIRE_GHDL=1), where it must be there."""
    import os
    import shutil

    if shutil.which("ghdl") is None:
        if os.environ.get("PUMACTL_REQUIRE_GHDL") == "1":
            pytest.fail("GHDL is required here (PUMACTL_REQUIRE_GHDL=1): "
                        "apt-get install -y ghdl ghdl-llvm")
        pytest.skip("GHDL not installed (apt-get install -y ghdl ghdl-llvm)")


@pytest.fixture
def small_disk(tmp_path):
    """``make(kib)`` -> a folder on a file system of ``kib`` KiB (a tmpfs; root only).

    Without root (or where mounting is refused) the test is skipped: the per-process
    RLIMIT_FSIZE, the other way to make writes fail, limits one file, not a disk.
    """
    import os
    import subprocess

    mounted = []

    def make(kib: int, *, read_only: bool = False):
        mnt = tmp_path / f"disk-{kib}k-{len(mounted)}"
        mnt.mkdir()
        options = f"size={kib}k" + (",ro" if read_only else "")
        if os.geteuid() != 0 or subprocess.run(
                ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(mnt)],
                capture_output=True, check=False).returncode != 0:
            pytest.skip("needs root to mount a small tmpfs")
        mounted.append(mnt)
        return mnt

    yield make
    for mnt in mounted:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, check=False)


# The longest tests (a minute or more each in CI), started before every other slow one.
LONGEST = ("test_the_default_export_fits_the_papers_chip", "test_the_vhdl_is_bit_exact",
           "test_serial_on_one_multiplier_in_ghdl", "test_sigkill_at_random_points",
           "cosim", "closed_loop_cosimulation")


def pytest_collection_modifyitems(config, items) -> None:
    """The slow tests first, the longest of them before the rest: with two workers
    stealing work, a long HDL run that starts last keeps one core busy alone at the
    end; started first, the short tests fill in around it."""
    def order(item) -> tuple[bool, bool]:
        slow = item.get_closest_marker("slow") is not None
        return (not slow, not any(name in item.name for name in LONGEST))

    items.sort(key=order)
