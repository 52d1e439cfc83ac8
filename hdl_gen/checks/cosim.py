"""Closed-loop cosimulation: the emitted VHDL in GHDL, driven by cocotb, with the Python plant.

:func:`run_cosim` converts the design, builds it in GHDL through
``cocotb_tools.runner`` and runs :mod:`hdl_gen.checks.cocotb.core_bench`. That test calls
:func:`pumactl.sim.simulate` itself, with a controller whose ``step``
drives the DUT's ports (start, wait for valid, read tau): the loop, plant,
reference and disturbance are exactly those of ``pumactl run``. The integer
model runs beside it on the same inputs, and every torque code is compared;
the result is written as JSON for the caller.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from hdl_gen.rtl.convert import ENTITY, Design, convert

ENV = "PUMACTL_COSIM"


def run_cosim(config: str | Path, overrides: list[str], periods: int, folder: Path,
              timeout: float = 1200.0) -> dict:
    """Cosimulate ``periods`` controller periods; return the test's JSON result.

    Raises
    ------
    RuntimeError
        If GHDL or cocotb is missing, or the cocotb test failed to run.
    """
    from cocotb_tools.check_results import get_results

    from pumactl import spec

    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    overrides = [*overrides, "controller.arithmetic=fixed"]
    scenario = spec.load(config, overrides)
    convert(Design.from_scenario(scenario, str(config)), folder, "VHDL")
    runner = ghdl_runner(folder, ENTITY)
    out = folder / "cosim.json"
    if out.exists():
        out.unlink()
    request = {"config": str(Path(config).resolve()), "set": list(overrides),
               "periods": int(periods), "out": str(out)}
    results_xml = runner.test(test_module="hdl_gen.checks.cocotb.core_bench", hdl_toplevel=ENTITY,
                              test_args=["--std=08"], plusargs=["--ieee-asserts=disable"],
                              extra_env={ENV: json.dumps(request)},
                              build_dir=folder, test_dir=folder)
    # runner.test() does not raise on a failed test outside pytest: read the results
    _, failed = get_results(results_xml)
    if failed or not out.exists():
        raise RuntimeError(f"the cocotb closed-loop test failed ({failed} failed); "
                           f"see {folder}")
    return json.loads(out.read_text())


def ghdl_runner(folder: Path, toplevel: str):
    """cocotb's GHDL runner with ``toplevel`` built from ``folder``'s converted VHDL
    (MyHDL's package first), the way every cosimulation here builds it."""
    from cocotb_tools.runner import get_runner

    from hdl_gen.toolchain import tools

    ghdl = tools.find("ghdl")
    if ghdl.found and Path(ghdl.command[0]).name == "ghdl-llvm":
        # cocotb runs `ghdl`; Debian's wrapper picks the backend from GHDL_BACKEND
        os.environ.setdefault("GHDL_BACKEND", "llvm")
    runner = get_runner("ghdl")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runner.build(vhdl_sources=[folder / "pck_myhdl_011.vhd", folder / f"{toplevel}.vhd"],
                     hdl_toplevel=toplevel, build_args=["--std=08"], build_dir=folder,
                     always=True)
    return runner


def requested_scenario(req: dict):
    """The cocotb request's scenario, its duration cut to ``req["periods"]`` periods."""
    from pumactl import spec

    scenario = spec.load(req["config"], req["set"])
    duration = (req["periods"] - 1) / scenario.controller.rate
    # loaded again with the duration (a replace would check per-joint values against 3)
    return spec.load(req["config"], [*req["set"], f"sim.duration={duration!r}"])


def model_closed_loop(scenario):
    """The integer model's own closed loop of ``scenario``, from a fresh controller: its
    torque codes (T, n) and positions (T, 1, n), the reference every cosimulation is
    held to."""
    from pumactl import control as controllers
    from pumactl.batch import runner
    from pumactl.sim import simulate

    setup = runner.build(scenario)
    fresh = controllers.make(scenario.controller, setup.model, sections=scenario.extensions)
    alone = simulate(setup.plant, fresh, setup.reference, setup.disturbance, setup.settings,
                     setup.q0, setup.qd0, setup.torque_limit)
    lsb = fresh.spec.formats["tau"].lsb
    return np.round(alone.tau[:, 0, :] / lsb).astype(np.int64), alone.q


class HardwareController:
    """A :class:`~pumactl.control.base.Controller` whose torques come from the DUT.

    ``sample`` is a blocking function (made by ``cocotb.task.resume``) that
    applies input codes, pulses start and returns the tau codes at valid.
    The integer model runs on the same codes, and each sample is compared.
    """

    def __init__(self, model, sample) -> None:
        self.model = model  # a FixedPointController (its quantiser and datapath)
        self.rate = model.rate
        self.sample = sample
        self.mismatches = 0
        self.samples = 0
        self.hw_tau: list[np.ndarray] = []

    def reset(self, n: int) -> None:
        if n != 1:
            raise ValueError("the cosimulation runs one plant")
        self.model.reset(1)

    def step(self, t, q, qd, q_d, qd_d, qdd_d):
        from pumactl.control import ControlOutput

        codes = self.model.quantize_inputs(q, qd, q_d, qd_d, qdd_d)
        hw = np.array(self.sample({k: v[0] for k, v in codes.items()}), dtype=np.int64)
        ref = self.model.datapath.sample(codes)
        self.samples += 1
        self.mismatches += int(np.any(hw != ref["tau"][0]))
        self.hw_tau.append(hw)
        f = self.model.spec.formats
        return ControlOutput(f["tau"].to_float(hw[None]), f["s"].to_float(ref["s"]))

    def signals(self) -> dict:
        return {}

    def kernel_law(self) -> None:
        """The torques come from the simulator, one control period at a time: the Python
        loop runs it."""
        return None

    def compiled_loop(self) -> None:
        return None

    def saturation_counts(self) -> dict:
        """The integer model's clamping events on the same codes."""
        return self.model.saturation_counts()


def request() -> dict:
    return json.loads(os.environ[ENV])
