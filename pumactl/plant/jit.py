"""numba's on-disk cache, made safe to fail: a cache is a speed-up, never a reason a run fails.

numba's ``cache=True`` looks for a folder it can write (beside the source, ``__pycache__``;
then the user's cache folder) when a function is *defined*, and writes the machine code
there when it is *compiled*. Two states of a machine make that fatal, on every run, until
someone deletes files by hand:

- no writable folder at all (a read-only home and install, as in ``docker --read-only``):
  numba raises "cannot cache function ... no locator available" at import;
- a full disk, or a folder that turned read-only: the write at compile time raises, and
  the run that needed the compile fails.

:func:`install` (called once, on importing this module) adds two last locators and
guards the write:

- :class:`_WarmReadOnlyLocator`: a ``__pycache__`` that exists and can be read but not
  written still serves the entries it holds (a warm read-only cache loads, it is not
  recompiled on every run);
- :class:`_ScratchLocator`: else a temporary folder of this process, so the code is
  compiled as without a cache (in memory, in effect) and the run goes on;
- a write that fails (``OSError``: full, read-only) is skipped with one ``warning:`` line
  for the process: the code is compiled and runs; only the next process compiles again;
- an index that does not unpickle (left by an older pumactl whose types were renamed:
  numba unpickles before it checks the source's stamp) is a miss, not an error.

These reach into ``numba.core.caching``, which is numba's private API (stable across
0.5x and 0.6x); where it has moved, :func:`install` does nothing and numba's own
behaviour stands.
"""

from __future__ import annotations

import atexit
import os
import pickle
import shutil
import sys
import tempfile

_warned: set[str] = set()
_scratch: list[str] = []


def _warn_once(key: str, text: str) -> None:
    if key not in _warned:
        _warned.add(key)
        print(f"warning: {text}", file=sys.stderr, flush=True)


def _scratch_dir() -> str:
    if not _scratch:
        folder = tempfile.mkdtemp(prefix="pumactl-numba-")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        _scratch.append(folder)
    return _scratch[0]


def _usable(cls, py_func, py_file):
    """A locator of class ``cls`` for the function, or None when its source file is gone
    or the locator's folder does not serve (``ensure_cache_path`` refuses)."""
    if not os.path.exists(py_file):
        return None
    locator = cls(py_func, py_file)
    try:
        locator.ensure_cache_path()
    except OSError:
        return None
    return locator


def install() -> bool:
    """Add the fallback locators and the guarded write to numba's cache (idempotent).

    Returns whether numba's caching internals were found and patched.
    """
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba missing: nothing to guard
        return False
    # CacheImpl (numba 0.60 and later) was _CacheImpl before
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    cache = getattr(caching, "Cache", None)
    tree = getattr(caching, "InTreeCacheLocator", None)
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin", None)
    base = getattr(caching, "_CacheLocator", None)
    if None in (impl, cache, tree, mixin, base) or not hasattr(impl, "_locator_classes"):
        return False  # pragma: no cover - another numba: its own behaviour stands
    if getattr(cache, "_pumactl_guarded", False):
        return True

    class _WarmReadOnlyLocator(tree):
        """A ``__pycache__`` beside the source that can be read but not written: its
        entries load; a new compile is not kept (the guarded write says so). One line
        per process, whichever module's folder it is."""

        def ensure_cache_path(self) -> None:
            path = self.get_cache_path()
            if not (os.path.isdir(path) and os.access(path, os.R_OK | os.X_OK)):
                raise OSError(f"{path}: no readable cache")

        @classmethod
        def from_function(cls, py_func, py_file):
            self = _usable(cls, py_func, py_file)
            if self is None:
                return None
            # only where this function's index is (else a writable user cache serves)
            name = os.path.splitext(os.path.basename(py_file))[0]
            qualname = py_func.__qualname__.replace("<", "").replace(">", "")
            index = (f"{name}.{qualname}-{py_func.__code__.co_firstlineno}.py"
                     f"{sys.version_info[0]}{sys.version_info[1]}"
                     f"{getattr(sys, 'abiflags', '')}.nbi")
            if not os.path.isfile(os.path.join(self.get_cache_path(), index)):
                return None
            _warn_once("ro", f"numba's cache "
                       f"{self.get_cache_path()} cannot be written: what it holds still "
                       "loads, new compiled code is not kept")
            return self

    class _ScratchLocator(mixin, base):
        """A temporary folder of this process: compiled as without a cache."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = os.path.join(_scratch_dir(),
                                            self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self):
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file):
            self = _usable(cls, py_func, py_file)
            if self is None:
                return None
            _warn_once("scratch", "no writable folder for numba's cache (the install and "
                       "the user cache folder are read-only): the compiled code is not "
                       "kept, so every run compiles it again; set NUMBA_CACHE_DIR to a "
                       "writable folder")
            return self

    # the warm read-only folder right after the writable one beside the source (before the
    # user-wide cache, which is empty for it); the scratch folder last of all
    classes = list(impl._locator_classes)
    at = classes.index(tree) + 1 if tree in classes else len(classes)
    impl._locator_classes = [*classes[:at], _WarmReadOnlyLocator, *classes[at:],
                             _ScratchLocator]
    save = cache.save_overload

    def save_overload(self, sig, data):
        try:
            return save(self, sig, data)
        except OSError as err:
            try:
                folder = self._impl.locator.get_cache_path()
            except AttributeError:  # pragma: no cover - another numba
                folder = ""
            _warn_once("save", f"numba's cache {folder} could not be "
                       f"written ({err.strerror or err}): the code is compiled and runs, "
                       "but the next run compiles it again")
            return None

    cache.save_overload = save_overload
    index_file = getattr(caching, "IndexDataCacheFile", None)
    if index_file is not None and hasattr(index_file, "_load_index"):
        load_index = index_file._load_index

        def _load_index(self):
            # numba unpickles an index before it compares the source's stamp: an index
            # left by an older pumactl whose types have since been renamed or removed
            # raised here (AttributeError: Can't get attribute ...) on every run after
            # an upgrade. Such an index is stale by definition: a miss, compiled again.
            try:
                return load_index(self)
            except (AttributeError, ImportError, EOFError, pickle.UnpicklingError,
                    TypeError, ValueError):
                return {}

        index_file._load_index = _load_index
    cache._pumactl_guarded = True
    return True


install()
