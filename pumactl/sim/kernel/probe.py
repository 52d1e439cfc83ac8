"""Whether the kernel's numba cache exists (else the next run compiles it)."""

from __future__ import annotations

from pumactl.plant.compiled import numba


def is_compiled_on_disk() -> bool:
    """Whether the kernel's numba cache exists (else the next run compiles it: about a
    minute on 2 cores, the lanes included).

    Reads numba's cache index path, a private detail: any surprise counts as cached,
    so that the only effect of this check, a notice, is never wrong twice.
    """
    if numba is None:
        return True
    try:
        from pathlib import Path

        from pumactl.sim.kernel.loop import _loop

        return Path(_loop._cache._cache_file._index_path).exists()
    except Exception:  # noqa: BLE001 - a notice is not worth a crash
        return True
