"""The cocotb test of :mod:`hdl_gen.checks.cosim` (run inside GHDL by cocotb; not a pytest
module)."""

from __future__ import annotations

import json
import time

import cocotb
import numpy as np
from cocotb.clock import Clock
from cocotb.task import bridge, resume
from cocotb.triggers import FallingEdge, RisingEdge

from hdl_gen.checks.cosim import HardwareController, request
from hdl_gen.design.datapath import INPUTS


@cocotb.test()
async def closed_loop(dut):
    """Run simulate() with the DUT as the controller; compare with the integer model."""
    from hdl_gen.checks.cosim import model_closed_loop, requested_scenario
    from pumactl.batch import runner
    from pumactl.sim import simulate

    req = request()
    scenario = requested_scenario(req)
    setup = runner.build(scenario)
    model = setup.controller
    joints = model.spec.joints
    cocotb.start_soon(Clock(dut.clk, 10, unit="ns").start())
    dut.start.value = 0
    dut.gain_we.value = 0
    dut.reset.value = 1
    for _ in range(3):
        await RisingEdge(dut.clk)
    dut.reset.value = 0
    await FallingEdge(dut.clk)
    latency = []

    @resume
    async def sample(codes):
        for name in INPUTS:
            for j in range(joints):
                getattr(dut, f"{name}_{j}").value = int(codes[name][j])
        while int(dut.ready.value) != 1:
            await FallingEdge(dut.clk)
        dut.start.value = 1
        await RisingEdge(dut.clk)
        await FallingEdge(dut.clk)
        dut.start.value = 0
        cycles = 0
        while int(dut.valid.value) != 1:
            await FallingEdge(dut.clk)
            cycles += 1
        latency.append(cycles)
        return [getattr(dut, f"tau_{j}").value.to_signed() for j in range(joints)]

    hardware = HardwareController(model, sample)
    started = time.perf_counter()
    result = await bridge(simulate)(setup.plant, hardware, setup.reference, setup.disturbance,
                                    setup.settings, setup.q0, setup.qd0, setup.torque_limit)
    wall = time.perf_counter() - started
    hw_tau = np.array(hardware.hw_tau)
    model_codes, model_q = model_closed_loop(scenario)
    identical = bool(np.array_equal(model_codes, hw_tau)
                     and np.array_equal(model_q, result.q))
    err = result.q[:, 0, :] - np.asarray(setup.reference.q)
    out = {"periods": int(hardware.samples), "mismatches_lockstep": hardware.mismatches,
           "identical_to_model_closed_loop": identical,
           "latency_cycles": latency[0] if latency else None,
           "rms_error": float(np.sqrt(np.mean(err**2))),
           "max_abs_tau_code": int(np.abs(hw_tau).max()), "wall_s": wall,
           "status": str(result.status[0])}
    with open(req["out"], "w") as fh:
        json.dump(out, fh, indent=2)
    assert hardware.mismatches == 0, f"{hardware.mismatches} samples differ from the model"
    assert identical, "the closed loop differs from the integer model's"
