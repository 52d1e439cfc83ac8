"""Compile caches in the states a careless or hostile machine leaves them: a stray or
damaged ``.pyc``, another function's code swapped in, a read-only cache (warm or cold, as
under ``docker --read-only``), a full disk. Each is repaired or worked around with one
line; none fails the run or gives wrong numbers.

The read-only and full states are real: a private mount namespace (``unshare -m``) with a
read-only bind mount or a tiny tmpfs, as root. Where that is not allowed, those skip.
"""

from __future__ import annotations

import importlib._bootstrap_external as bootstrap
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from pumactl.plant import codecache
from tests.conftest import ROOT
from tests.test_codecache import CHILD, DECORATOR, SOURCE

# every test here runs fresh Python processes that compile (2 to 6 s each): the full
# suite's, not the fast loop's
pytestmark = pytest.mark.slow


def _child_env(cache) -> dict:
    return {**os.environ, codecache.ENV: str(cache)}


def _run_child(cache, source: str, *, prefix: str = "") -> subprocess.CompletedProcess:
    """The cache's child process; ``prefix`` is shell run first in a private mount
    namespace (a read-only bind mount, a tmpfs) when given."""
    args = [sys.executable, "-c", CHILD, source, "twice", DECORATOR]
    if prefix:
        import shlex

        args = ["unshare", "-m", "sh", "-c", f"{prefix} && exec {shlex.join(args)}"]
    return subprocess.run(args, cwd=ROOT, env=_child_env(cache), capture_output=True,
                          text=True, timeout=300)


def _namespaces_work(tmp_path) -> bool:
    if shutil.which("unshare") is None or os.geteuid() != 0:
        return False
    probe = tmp_path / "probe"
    probe.mkdir()
    res = subprocess.run(["unshare", "-m", "sh", "-c",
                          f"mount --bind -o ro {probe} {probe} && ! touch {probe}/x"],
                         capture_output=True, timeout=30)
    return res.returncode == 0


@pytest.fixture
def namespaces(tmp_path):
    if not _namespaces_work(tmp_path):
        pytest.skip("needs root and unshare -m (a private mount namespace)")


def _entry(cache):
    return next(cache.glob("gen_*.py"))


def test_a_stray_pyc_is_never_executed(tmp_path):
    """A ``.pyc`` whose header matches the module (so Python's import would take it) but
    whose code is another function's: the verified text runs, the result is right."""
    cache = tmp_path / "cache"
    source = SOURCE.format(k=5)
    assert _run_child(cache, source).stdout.splitlines()[-1] == "compiled 5 7 9 11"
    module = _entry(cache)
    for compiled in (cache / "__pycache__").glob("*.nb[ic]"):
        compiled.unlink()
    evil = compile(module.read_text().replace("+ 5", "+ 500"), str(module), "exec")
    st = module.stat()
    pyc = bootstrap.cache_from_source(str(module))
    os.makedirs(os.path.dirname(pyc), exist_ok=True)
    with open(pyc, "wb") as f:
        f.write(bootstrap._code_to_timestamp_pyc(evil, st.st_mtime, st.st_size))
    out = _run_child(cache, source).stdout.splitlines()[-1]
    assert out == "compiled 5 7 9 11", out
    assert _run_child(cache, source).stdout.splitlines()[-1] == "cached 5 7 9 11"


def test_another_functions_compiled_code_swapped_in_is_removed_and_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    one, two = SOURCE.format(k=6), SOURCE.format(k=7).replace("twice", "twice_b")
    _run_child(cache, one)
    args = [sys.executable, "-c", CHILD.replace('"twice"', "sys.argv[2]"), two, "twice_b",
            DECORATOR]
    subprocess.run(args, cwd=ROOT, env=_child_env(cache), check=True, capture_output=True,
                   timeout=300)
    data = sorted((cache / "__pycache__").glob("*.nbc"))
    assert len(data) == 2
    target = next(p for p in data if p.name.startswith("gen_") and "twice-" in p.name
                  and "twice_b" not in p.name)
    other = next(p for p in data if p != target)
    shutil.copyfile(other, target)  # the other function's machine code under this name
    res = _run_child(cache, one)
    assert res.stdout.splitlines()[-1] == "compiled 6 8 10 12", res.stdout + res.stderr
    assert "was damaged: removed, compiled again" in res.stderr
    assert _run_child(cache, one).stdout.splitlines()[-1] == "cached 6 8 10 12"


def test_a_warm_read_only_cache_loads_and_is_not_recompiled(tmp_path, namespaces):
    cache = tmp_path / "cache"
    source = SOURCE.format(k=8)
    _run_child(cache, source)
    res = _run_child(cache, source, prefix=f"mount --bind -o ro {cache} {cache}")
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "cached 8 10 12 14", res.stdout + res.stderr
    assert "Traceback" not in res.stderr


def test_a_cold_read_only_cache_compiles_in_memory_with_one_line(tmp_path, namespaces):
    cache = tmp_path / "cache"
    cache.mkdir()
    res = _run_child(cache, SOURCE.format(k=9), prefix=f"mount --bind -o ro {cache} {cache}")
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "compiled 9 11 13 15"
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "cannot be written" in warnings[0], res.stderr


def test_a_full_cache_disk_compiles_and_runs_with_one_line(tmp_path, namespaces):
    """The generated module fits, numba's machine code does not: the write is skipped
    with one line and the code runs."""
    cache = tmp_path / "cache"
    source = SOURCE.format(k=10)
    _run_child(tmp_path / "warm", source)  # the module text, to place on the small disk
    module = _entry(tmp_path / "warm")
    fill = (f"mount -t tmpfs -o size=64k tmpfs {cache} && cp {module} {cache}/ && "
            f"(dd if=/dev/zero of={cache}/fill bs=1k count=1000 2>/dev/null; true)")
    cache.mkdir()
    res = _run_child(cache, source, prefix=fill)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "compiled 10 12 14 16"
    assert "could not be written" in res.stderr and "Traceback" not in res.stderr


NUMBA_MODULE = textwrap.dedent("""\
    import numba
    from pumactl.plant import jit  # noqa: F401
    @numba.njit(cache=True)
    def thrice(x):
        return 3 * x
    print(thrice(5))
    """)


def test_no_writable_folder_for_numba_is_one_line_not_cannot_cache(tmp_path, namespaces):
    """numba's own failure ("cannot cache function ... no locator available") when the
    source folder and the user cache are read-only and hold nothing: compiled in a
    scratch folder with one line instead."""
    src = tmp_path / "src"
    src.mkdir()
    (src / "thricemod.py").write_text(NUMBA_MODULE)
    home = tmp_path / "home"
    home.mkdir()
    env = {**os.environ, "HOME": str(home), "XDG_CACHE_HOME": str(home / ".cache"),
           "PYTHONPATH": f"{src}{os.pathsep}{ROOT}"}
    env.pop("NUMBA_CACHE_DIR", None)
    res = subprocess.run(["unshare", "-m", "sh", "-c",
                          f"mount --bind -o ro {src} {src} && mount --bind -o ro {home} {home}"
                          f" && exec {sys.executable} -c 'import thricemod'"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "15"
    assert "no writable folder for numba's cache" in res.stderr
    assert "cannot cache function" not in res.stderr


@pytest.mark.slow  # compiles the kernel first when this checkout's cache is cold
def test_a_run_with_a_read_only_install_and_home_loads_the_warm_kernel(tmp_path, namespaces):
    """``docker --read-only`` with a warm cache: the install's ``__pycache__`` and the
    user's cache folder both read-only. The run loads the compiled kernel and finishes;
    before, numba refused with "cannot cache function"."""
    home = tmp_path / "home"
    (home / ".cache").mkdir(parents=True)
    env = {**os.environ, "HOME": str(home), "XDG_CACHE_HOME": str(home / ".cache")}
    env.pop("NUMBA_CACHE_DIR", None)
    run = [sys.executable, "-m", "pumactl", "run", "configs/step_noise.yaml", "--set",
           "sim.duration=0.05", "--no-plots"]
    warm = subprocess.run([*run, "--out", str(tmp_path / "warm")], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    package = ROOT / "pumactl"
    import shlex

    res = subprocess.run(["unshare", "-m", "sh", "-c",
                          f"mount --bind -o ro {package} {package} && mount --bind -o ro "
                          f"{home} {home} && exec {shlex.join(run)} --out {tmp_path / 'ro'}"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "cannot cache function" not in res.stderr
    assert "compiling the simulation kernel" not in res.stderr  # loaded, not recompiled
    assert (tmp_path / "ro").is_dir()


def test_a_damaged_pyc_beside_the_module_is_never_read(tmp_path):
    """A ``.pyc`` whose header matches the module (so the import system takes it) and
    whose body is damaged ("bad marshal data" to Python's import): the verified text
    runs."""
    cache = tmp_path / "cache"
    source = SOURCE.format(k=11)
    _run_child(cache, source)
    module = _entry(cache)
    st = module.stat()
    good = bootstrap._code_to_timestamp_pyc(compile(module.read_text(), str(module), "exec"),
                                            st.st_mtime, st.st_size)
    pyc = bootstrap.cache_from_source(str(module))
    os.makedirs(os.path.dirname(pyc), exist_ok=True)
    with open(pyc, "wb") as f:
        f.write(bytes(good[:16]) + b"\xff" * (len(good) - 16))  # the header kept, the code not
    res = _run_child(cache, source)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "cached 11 13 15 17"


_TYPED = '''
from typing import NamedTuple

import numba

from pumactl.plant import jit  # noqa: F401 - pumactl's guards on numba's cache


class {name}(NamedTuple):
    x: float


@numba.njit(cache=True)
def twice(b):
    return 2.0 * b.x


print(twice({name}(1.5)))
'''


def test_an_index_left_by_an_older_version_with_renamed_types_recompiles(tmp_path):
    """numba unpickles a cache index before it checks the source's stamp: an index that
    names a type the new source no longer has (a bundle renamed in an upgrade) raised
    AttributeError on every run. pumactl treats it as a miss: compiled again, and the
    run goes on with the right answer."""
    module = tmp_path / "typed_mod.py"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{tmp_path}"}

    def run():
        return subprocess.run([sys.executable, "-c", "import typed_mod"], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=300)

    module.write_text(_TYPED.format(name="Old"))
    first = run()
    assert first.returncode == 0 and first.stdout.strip() == "3.0", first.stderr
    assert list((tmp_path / "__pycache__").glob("typed_mod.twice-*.nbi"))
    module.write_text(_TYPED.format(name="New"))  # the type the index names is gone
    again = run()
    assert again.returncode == 0, again.stderr
    assert again.stdout.strip() == "3.0" and "Traceback" not in again.stderr
