"""Checks for a plugin's tests: its law in the compiled kernel is its numpy law.

A law in the kernel (:class:`pumactl.control.lane_law.LaneLaw`) is a second
implementation of the controller's numpy ``law``; the core's tests hold every built-in
pair to 1e-12 (scaled by the signal's size) through the whole closed loop, and a
plugin's tests hold its own the same way::

    from pumactl import spec
    from pumactl.testing import assert_kernel_matches

    def test_my_law_in_the_kernel():
        assert_kernel_matches([spec.from_dict({"controller": {"type": "my_law"}})])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from pumactl.batch import runner
from pumactl.sim.loop import simulate


def both_engines(scenarios: Sequence) -> tuple:
    """(numpy loop result, compiled kernel result) of one batch of ``scenarios``."""
    setup = runner.build_batch(list(scenarios))
    results = {}
    for engine in ("numpy", "numba"):
        settings = replace(setup.settings, engine=engine)
        results[engine] = simulate(setup.plant, setup.controller, setup.reference,
                                   setup.disturbance, settings, setup.q0, setup.qd0,
                                   setup.torque_limit)
    return results["numpy"], results["numba"]


def assert_same(a, b, atol: float = 1e-12, signals: bool = True) -> None:
    """Two results are the same run: q, qd, tau, s and the disturbance within ``atol``
    times each series' largest magnitude, the same NaNs, statuses and divergences, and
    (``signals``) the same recorded signals."""
    for name in ("q", "qd", "tau", "s", "disturbance"):
        _close(getattr(a, name), getattr(b, name), atol, name)
    if signals:
        assert sorted(a.extras) == sorted(b.extras), (sorted(a.extras), sorted(b.extras))
        for name in a.extras:
            _close(a.extras[name], b.extras[name], atol, name)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.diverged_joint, b.diverged_joint)
    np.testing.assert_array_equal(a.valid, b.valid)


def _close(x, y, atol, name) -> None:
    assert x.shape == y.shape, name
    np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
    np.testing.assert_allclose(x, y, rtol=0, atol=atol * max(1.0, np.nanmax(np.abs(x))),
                               equal_nan=True, err_msg=name)


def assert_kernel_matches(scenarios: Sequence, atol: float = 1e-12) -> None:
    """The batch of ``scenarios`` runs in the compiled kernel (its controller gives a
    kernel law) and gives the numpy loop's results (:func:`assert_same`)."""
    setup = runner.build_batch(list(scenarios))
    assert setup.controller.kernel_law() is not None, \
        f"{type(setup.controller).__name__} gives no kernel law"
    a, b = both_engines(scenarios)
    assert_same(a, b, atol)
