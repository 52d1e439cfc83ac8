"""The one place that decides how a closed loop runs: the compiled kernel or the Python loop.

A controller says whether the kernel can run its law (``kernel_law()``, see
:class:`pumactl.control.base.KernelLaw`); this module adds what the loop needs
besides the law (RK4, numba installed) and the user's ``sim.engine``:

- the whole loop compiled in numba (:mod:`pumactl.sim.kernel`, "the kernel");
- :func:`pumactl.sim.loop.simulate`'s loop, the controller in numpy and the
  plant's RK4 control period compiled in numba (``plant_compiled``), unless
  ``sim.engine: numpy`` asks for the pure numpy reference.

One vocabulary (docs/architecture.md): an *engine* is ``numba`` (compiled) or
``numpy`` (the reference); ``sim.engine: auto`` takes numba wherever it can.
"""

from __future__ import annotations

from dataclasses import dataclass

from pumactl.plant import compiled as plant_compiled
from pumactl.plant.puma560 import Puma560
from pumactl.spec import registry
from pumactl.spec.errors import FieldError


@dataclass(frozen=True)
class Engine:
    """How one loop runs."""

    kernel: bool           # the whole loop runs compiled (numba), in pumactl.sim.kernel
    plant_compiled: bool   # else: the numpy loop's RK4 step runs in numba


def own_loop(controller):
    """The controller's own compiled loop (:class:`pumactl.sim.kernel.OwnLoop`), if it
    brings one (``compiled_loop()`` of the :class:`~pumactl.control.base.Controller`
    protocol), else None."""
    return controller.compiled_loop()


def select(controller, settings, plant=None) -> Engine:
    """The engine for ``controller`` under ``settings`` (a :class:`SimSpec`), on
    ``plant`` (default: the paper's arm).

    An arm's chain (``plant.arm``) runs in numpy: the compiled loop and the compiled
    RK4 step are the paper's AKB arm's.

    Raises
    ------
    FieldError
        ``sim.engine: numba`` for a loop the kernel cannot run, saying why.
    """
    numba = plant_compiled.available()
    law = controller.kernel_law()
    if settings.engine == "numpy":
        return Engine(kernel=False, plant_compiled=False)
    if plant is not None and not isinstance(plant, Puma560):
        # an arm of plant.arm: the numpy loop, its RK4 period compiled when the plant
        # brings one (pumactl.plant.chain_loop, the arm's generated code); the
        # whole-loop kernel is the AKB arm's
        stepper = hasattr(plant, "rk4_stepper") and settings.integrator == "rk4"
        if settings.engine == "numba" and not stepper:
            raise FieldError("sim.engine", "numba was asked for, but this arm's plant is "
                             "not compiled here (numba missing, or integrator rk45); use "
                             "engine auto or numpy")
        return Engine(kernel=False, plant_compiled=stepper)
    if numba and settings.integrator == "rk4" and (law is not None or own_loop(controller)):
        return Engine(kernel=True, plant_compiled=True)
    if settings.engine == "numba":
        if not numba:
            why = "numba is not installed (pip install numba)"
        elif settings.integrator != "rk4":
            why = f"the kernel integrates with rk4, not {settings.integrator}"
        else:
            with_kernel = [name for name, kind in registry.controller_types().items()
                           if kind.kernel is not None]
            why = (f"the {type(controller).__name__} law as configured has no kernel (the "
                   f"kernel runs the {', '.join(with_kernel)} laws; the fuzzy_smc with "
                   "triangular sets in float, lambda tuning included)")
        raise FieldError("sim.engine", f"numba was asked for, but {why}; use engine auto "
                         "or numpy")
    return Engine(kernel=False, plant_compiled=numba and settings.integrator == "rk4")
