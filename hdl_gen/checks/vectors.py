"""Test vectors: input sequences for the RTL, with the integer model's expected torques.

The datapath has state (the consequent memories, the previous velocity), so a
vector file is a *sequence*: every simulator must apply it in order from reset.
Three kinds of samples are interleaved:

- random codes over each input's whole range;
- saturation extremes: every input at its bound, at minus its bound, or 0, so
  that each narrowing clamps in both directions;
- sign changes of s: q close to q_d and a small velocity, alternating in sign,
  so that s, sat(s/phi) and the adaptation change sign from sample to sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hdl_gen.bittrue.model import IntegerDatapath
from hdl_gen.design.datapath import INPUTS
from hdl_gen.design.fixed import FixedSpec


@dataclass(frozen=True)
class BenchPorts:
    """What a testbench of the exported controller declares: the data ports and the
    torques in port order, every port's width, and the line that says what a vector
    file's line holds (both testbenches read the same files)."""

    order: list[str]           # every port, as the design declares them
    data: list[str]            # the input ports, per input and joint
    taus: list[str]
    width: dict[str, int]      # port -> bits
    per_line: str

    @classmethod
    def of(cls, spec: FixedSpec) -> BenchPorts:
        from hdl_gen.rtl.top import output_names, port_names, port_order, ports

        sig, n = ports(spec), spec.joints
        data = port_names(spec)
        return cls(port_order(spec), data, output_names(spec),
                   {name: len(s) for name, s in sig.items()},
                   f"per line {len(data)} input codes (q_0..qdd_d_{n - 1}) and {n} "
                   "expected tau codes.")


def make_inputs(spec: FixedSpec, count: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``count`` samples of input codes, name -> (count, n) int64, n the spec's joints (see
    the module doc)."""
    rng = np.random.default_rng(seed)
    n = spec.joints
    kind = rng.integers(0, 3, size=count)  # 0 random, 1 extremes, 2 sign changes of s
    out = {}
    for name in spec.law.inputs:
        fmt = spec.formats[spec.law.input_formats[name]]
        top = fmt.max_int
        codes = rng.integers(-top, top + 1, size=(count, n))
        extremes = rng.choice(np.array([-top, 0, top]), size=(count, n))
        codes = np.where((kind == 1)[:, None], extremes, codes)
        out[name] = codes
    # sign changes of s: e and edot a few LSB around 0, alternating sign
    small = kind == 2
    sign = np.where(np.arange(count) % 2 == 0, 1, -1)[:, None]
    q_d = out["q_d"]
    jitter = rng.integers(1, 64, size=(count, n)) * sign
    q_close = np.clip(q_d + jitter, -spec.formats["q"].max_int, spec.formats["q"].max_int)
    out["q"] = np.where(small[:, None], q_close, out["q"])
    vel = sign * rng.integers(0, 32, size=(count, n))
    out["qd"] = np.where(small[:, None], out["qd_d"] + vel, out["qd"])
    out["qd"] = np.clip(out["qd"], -spec.formats["qd"].max_int, spec.formats["qd"].max_int)
    return out


def expected(spec: FixedSpec, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The integer model's outputs for the sequence, from reset: name -> (count, n)."""
    datapath = IntegerDatapath(spec, 1)
    count = len(inputs["q"])
    tau = np.zeros((count, spec.joints), dtype=np.int64)
    s = np.zeros((count, spec.joints), dtype=np.int64)
    for k in range(count):
        out = datapath.sample({n: inputs[n][k][None] for n in spec.law.inputs})
        tau[k], s[k] = out["tau"][0], out["s"][0]
    return {"tau": tau, "s": s, "saturations": {k: int(v.sum())
                                                for k, v in datapath.saturations.items()}}


def write_vector_file(path, inputs: dict[str, np.ndarray], tau: np.ndarray) -> None:
    """One line per sample: the input codes (q_0 .. qdd_d_{n-1}, 15 for 3 joints) then the
    n torque codes."""
    joints = tau.shape[1]
    cols = [inputs[name][:, j] for name in inputs for j in range(joints)] + \
        [tau[:, j] for j in range(joints)]
    table = np.stack(cols, axis=1)
    np.savetxt(path, table, fmt="%d")


def read_vector_file(path, names: tuple[str, ...] = INPUTS
                     ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The inputs (name -> (count, n)) and the expected torques (count, n) of a vector file;
    n follows from its columns (one per input and joint, then one per joint)."""
    table = np.loadtxt(path, dtype=np.int64, ndmin=2)
    n = table.shape[1] // (len(names) + 1)
    inputs = {name: table[:, n * i:n * i + n] for i, name in enumerate(names)}
    return inputs, table[:, n * len(names):n * len(names) + n]
