"""The disk cache of generated numba code (pumactl.plant.codecache)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from pumactl.plant import codecache
from tests.conftest import ROOT

SOURCE = textwrap.dedent("""\
    def twice(x, out):
        for i in range(x.shape[0]):
            out[i] = 2 * x[i] + {k}
    """)
DECORATOR = "@numba.njit(cache=True, nogil=True)"

# a child process: load the code through the cache, say whether it was cached, run it
CHILD = textwrap.dedent("""\
    import sys
    import numpy as np
    from pumactl.plant import codecache
    fn, cached = codecache.load(sys.argv[1], sys.argv[2], sys.argv[3], notice=print)
    x = np.arange(4, dtype=np.int64)
    out = np.zeros(4, dtype=np.int64)
    fn(x, out)
    print("cached" if cached else "compiled", *out.tolist())
    """)


def child(tmp_path, source: str, name: str = "twice") -> subprocess.CompletedProcess:
    env = {**os.environ, codecache.ENV: str(tmp_path / "cache")}
    return subprocess.run([sys.executable, "-c", CHILD, source, name, DECORATOR], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300, check=True)


@pytest.mark.slow  # four interpreters, each compiling or loading
def test_a_second_process_pays_no_compilation(tmp_path):
    first = child(tmp_path, SOURCE.format(k=1)).stdout.splitlines()
    second = child(tmp_path, SOURCE.format(k=1)).stdout.splitlines()
    assert first[0].startswith("compiling generated code")  # the one-line notice
    assert first[-1] == "compiled 1 3 5 7"
    assert second == ["cached 1 3 5 7"]  # no notice, no compilation
    # another source is another entry
    assert child(tmp_path, SOURCE.format(k=2)).stdout.splitlines()[-1] == "compiled 2 4 6 8"
    assert len(list((tmp_path / "cache").glob("gen_*.py"))) == 2


def test_the_folder_follows_the_override_or_the_platform(monkeypatch, tmp_path):
    monkeypatch.setenv(codecache.ENV, str(tmp_path / "x"))
    assert codecache.cache_dir() == tmp_path / "x"
    monkeypatch.delenv(codecache.ENV)
    import platformdirs

    assert codecache.cache_dir() == \
        __import__("pathlib").Path(platformdirs.user_cache_dir("pumactl")) / "generated"


@pytest.mark.slow  # five interpreters
def test_a_truncated_module_or_a_broken_numba_entry_is_rebuilt(tmp_path):
    source = SOURCE.format(k=3)
    child(tmp_path, source)
    module = next((tmp_path / "cache").glob("gen_*.py"))
    whole = module.read_text()
    module.write_text(whole[:40])  # a torn write
    # rewritten whole; numba's code, compiled from that same text, may stand
    assert child(tmp_path, source).stdout.splitlines()[-1].endswith(" 3 5 7 9")
    assert module.read_text() == whole
    assert child(tmp_path, source).stdout.splitlines()[-1] == "cached 3 5 7 9"
    for data in (tmp_path / "cache" / "__pycache__").glob("*.nbc"):
        data.write_bytes(b"not a pickle")
    assert child(tmp_path, source).stdout.splitlines()[-1] == "compiled 3 5 7 9"
    assert child(tmp_path, source).stdout.splitlines()[-1] == "cached 3 5 7 9"


def test_an_unwritable_folder_compiles_in_memory(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(codecache.ENV, str(blocker / "cache"))  # under a file: cannot exist
    fn, cached = codecache.load(SOURCE.format(k=4), "twice", DECORATOR)
    out = np.zeros(2, dtype=np.int64)
    fn(np.arange(2, dtype=np.int64), out)
    assert not cached and out.tolist() == [4, 6]


@pytest.mark.slow  # compiles the default design's datapath, twice
def test_a_process_killed_mid_compile_leaves_an_entry_the_next_one_rebuilds(tmp_path):
    """Kill the first process while numba compiles (the module is written, numba's
    files are not yet); the next process compiles again and gets the right torques."""
    script = textwrap.dedent("""\
        import sys
        from pathlib import Path
        import numpy as np
        from hdl_gen.bittrue.compiled_model import compile_sample
        from hdl_gen.design.fixed import from_scenario
        from hdl_gen.bittrue.model import IntegerDatapath
        from hdl_gen.checks.vectors import expected, make_inputs
        from pumactl.spec import load
        spec = from_scenario(load(Path("configs/fpga.yaml")))
        print("start", flush=True)
        fn, layout = compile_sample(spec)
        dp = IntegerDatapath(spec, 1, engine="numba")
        inputs = make_inputs(spec, 20, seed=2)
        want = expected(spec, inputs)["tau"]
        got = np.array([dp.sample({n: v[k][None] for n, v in inputs.items()})["tau"][0]
                        for k in range(20)])
        print("equal" if np.array_equal(got, want) else "DIFFERENT", flush=True)
        """)
    env = {**os.environ, codecache.ENV: str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cache = tmp_path / "cache"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(cache.glob("gen_*.py")):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    time.sleep(0.5)  # inside numba's compilation (it takes seconds)
    assert not list(cache.glob("__pycache__/*.nbi")), "compiled before the kill"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=True)
    assert "compiling the fixed-point datapath" in done.stderr
    assert done.stdout.splitlines()[-1] == "equal"
    assert list(cache.glob("__pycache__/*.nbi"))  # and now it is cached
    again = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=300, check=True)
    assert "compiling" not in again.stderr and again.stdout.splitlines()[-1] == "equal"
