"""The compiled closed loop: the same sampled-data simulation as
:func:`pumactl.sim.loop.simulate`, for the laws that declare a kernel law, in one
numba kernel.

Why a second implementation: the numpy loop pays about 1 us of interpreter
overhead per array operation, so a single 10 s run costs over a second and a
batch tops out near 3e5 run-steps/s. Here every batch member runs its whole
time loop in compiled code, members in parallel threads.

What keeps it one model: this module owns only the loop (sampling, noise,
zero-order hold, divergence, records). The plant's dynamics are
:mod:`pumactl.plant.compiled` (the plant's own coefficient matrix, not a
restatement), and the control laws are :mod:`pumactl.control.lanes`,
selected by the controller's ``kernel_law()``. Tests hold this loop to the
numpy loop to 1e-12 rad over a batch of varied scenarios.

numba compiles the kernel on first use and caches it on disk; later
processes load it in a fraction of a second.

The package, by job: :mod:`.steps` (the per-period steps every compiled loop takes
around its law, a declared API that the FPGA plugin's generated loop calls too),
:mod:`.bundles` (the loop's argument bundles), :mod:`.loop` (the lane loop),
:mod:`.driver` (the host side: the bundles built, the batch cut into blocks over
threads, the result) and :mod:`.probe` (whether the kernel is compiled on disk). The
law's arrays are marshalled beside the laws (:mod:`pumactl.control.marshal`).
"""

from pumactl.plant.compiled import available
from pumactl.sim.kernel.driver import INJECT, OwnLoop, simulate_compiled
from pumactl.sim.kernel.probe import announce_default, is_compiled_on_disk

__all__ = ["INJECT", "OwnLoop", "announce_default", "available", "is_compiled_on_disk",
           "simulate_compiled"]
