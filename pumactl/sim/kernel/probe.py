"""Whether the kernel's numba cache exists (else the next run compiles it)."""

from __future__ import annotations

from pumactl.plant.compiled import numba


def default_law():
    """The default controller type's lane law (boundary_layer's), or None."""
    from pumactl.spec import registry

    return next(iter(registry.controller_types().values())).kernel


def announce_default() -> bool:
    """Whether the default law's loop is still to compile; if so, it is recorded as
    announced, so that the loop's own notice does not say it a second time."""
    if is_compiled_on_disk():
        return False
    law = default_law()
    if law is not None:
        from pumactl.sim.kernel.loop import ANNOUNCED

        ANNOUNCED.add(law.name)
    return True


def is_compiled_on_disk() -> bool:
    """Whether the default law's (boundary_layer's) lane loop is cached on disk (else the
    next run compiles it: about a minute on 2 cores, the lanes included).

    Asks the code cache, which reads numba's index (a private detail): any surprise
    counts as cached, so that the only effect of this check, a notice, is never wrong
    twice.
    """
    if numba is None:
        return True
    try:
        from pumactl.sim.kernel.loop import is_cached

        law = default_law()
        return law is None or is_cached(law)
    except Exception:  # noqa: BLE001 - a notice is not worth a crash
        return True
