"""Drive the RTL in MyHDL's simulator with a sequence of control samples."""

from __future__ import annotations

import numpy as np
from myhdl import (
    Simulation,
    StopSimulation,
    block,
    delay,
    instance,
)

from hdl_gen.design.datapath import INPUTS
from hdl_gen.design.fixed import FixedSpec
from hdl_gen.rtl import myhdl_frames  # noqa: F401  (a lighter caller lookup for MyHDL)
from hdl_gen.rtl.top import instantiate, ports


def simulate_rtl(spec: FixedSpec, inputs: dict[str, np.ndarray],
                 gain_writes: list[tuple[int, int]] = (),
                 inflight_writes: dict[int, list[tuple[int, int]]] | None = None,
                 **options) -> dict:
    """Run K control samples through the RTL in MyHDL.

    Parameters
    ----------
    inputs : name -> (K, n) int codes, n the spec's joints (see
        :data:`hdl_gen.bittrue.model.INPUTS`)
    gain_writes : (address, code) pairs written through the gain port after reset
    inflight_writes : sample k -> (address, code) pairs written one per cycle while
        sample k is in flight (after its accepting edge, before its valid); the design
        must keep them out of sample k (its gains are those at its start) and use them
        from sample k + 1 on
    **options : architecture, pipeline, gains

    Returns
    -------
    dict with ``tau`` (K, n) int codes and ``latency`` (cycles from the start edge
    to valid, measured).
    """
    sig = ports(spec)
    dut = instantiate(spec, sig, **options)
    k_total = len(next(iter(inputs.values())))
    tau = np.zeros((k_total, spec.joints), dtype=np.int64)
    measured = []

    @block
    def bench():
        @instance
        def clock():
            while True:
                yield delay(5)
                sig["clk"].next = not sig["clk"]

        @instance
        def drive():
            sig["reset"].next = 1
            for _ in range(2):
                yield sig["clk"].posedge
            sig["reset"].next = 0
            for address, code in gain_writes:
                yield sig["clk"].negedge
                sig["gain_we"].next = 1
                sig["gain_addr"].next = address
                sig["gain_data"].next = code
                yield sig["clk"].posedge
                yield sig["clk"].negedge
                sig["gain_we"].next = 0
            for k in range(k_total):
                yield sig["clk"].negedge
                while not sig["ready"]:  # e.g. the consequent memories' clearing sweep
                    yield sig["clk"].negedge
                for name in INPUTS:
                    for j in range(spec.joints):
                        sig[f"{name}_{j}"].next = int(inputs[name][k, j])
                sig["start"].next = 1
                yield sig["clk"].posedge
                cycles = 0
                yield sig["clk"].negedge
                sig["start"].next = 0
                pending = list((inflight_writes or {}).get(k, []))
                while not sig["valid"]:
                    if pending:  # one write a cycle, while the sample is in flight
                        address, code = pending.pop(0)
                        sig["gain_we"].next = 1
                        sig["gain_addr"].next = address
                        sig["gain_data"].next = code
                    else:
                        sig["gain_we"].next = 0
                    yield sig["clk"].posedge
                    cycles += 1
                    yield delay(1)
                sig["gain_we"].next = 0
                if pending:
                    raise ValueError(f"sample {k}: {len(pending)} in-flight writes left "
                                     f"over; the latency is {cycles} cycles")
                measured.append(cycles)
                for j in range(spec.joints):
                    tau[k, j] = int(sig[f"tau_{j}"].val)
            raise StopSimulation

        return clock, drive

    Simulation(dut, bench()).run(quiet=1)
    return {"tau": tau, "latency": measured[0] if measured else None}
