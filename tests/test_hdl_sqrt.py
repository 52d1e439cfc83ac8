"""The square-root family: one primitive, bit-identical in every backend.

A probe law (the SMC-only design's formats, its sample replaced) takes sqrt of a
signed difference, of a sum that reaches the top of the result's format (so the clamp
acts), and of a value shifted right into the root's format; the integer model, the
generated numba model, the MyHDL RTL (parallel, shared and serial architectures) and
the range proof must agree on every sample."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hdl_gen.bittrue.model import IntegerDatapath
from hdl_gen.checks.vectors import make_inputs
from hdl_gen.design import graph
from hdl_gen.design.fixed import QFormat, from_scenario
from hdl_gen.design.law import DatapathLaw
from hdl_gen.design.sqrt import isqrt_codes
from pumactl import spec as spec_

from .conftest import CONFIGS


def probe_sample(ops) -> None:
    f = ops.spec.formats
    q, q_d = ops.input("q", f["q"]), ops.input("q_d", f["q"])
    qd = ops.input("qd", f["qd"])
    e = ops.sub(q, q_d, f["e"], "e")
    root = ops.sqrt(e, f["tau"], "root_e")                  # a left shift, negatives to 0
    small = QFormat(5, 3)                                   # top 1.875: the clamp acts
    wide = ops.add(qd, q, f["qd"], "wide")
    clamped = ops.sqrt(wide, small, "root_clamped")
    coarse = ops.sqrt(qd, QFormat(12, 1), "root_coarse")   # a right shift
    total = ops.add(root, ops.add(clamped, coarse, f["tau"], "sum1"), f["tau"], "sum2")
    ops.output("tau", total)
    ops.output("s", e)


@pytest.fixture(scope="module")
def probe():
    base = from_scenario(spec_.load(CONFIGS / "fpga_smc.yaml"), "fpga_smc.yaml")
    law = replace(base.law, name="sqrt_probe", families=("sqrt",), sample=probe_sample)
    return replace(base, law=law)


def test_isqrt_codes_is_exact():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.integers(0, 2**62, 2000), np.arange(0, 300),
                        np.array([r * r + d for r in (1, 2**15, 2**31 - 1) for d in (-1, 0, 1)])])
    assert list(isqrt_codes(x)) == [math.isqrt(int(v)) for v in x]


def test_the_backends_agree_bit_for_bit(probe):
    from hdl_gen.checks.verify import simulate_rtl

    inputs = make_inputs(probe, 60, seed=5)
    numpy_dp = IntegerDatapath(probe, 60)
    ref = numpy_dp.sample(inputs)
    assert numpy_dp.saturations["root_clamped"].sum() > 0  # the clamp was exercised
    compiled = IntegerDatapath(probe, 60, engine="numba").sample(inputs)
    np.testing.assert_array_equal(compiled["tau"], ref["tau"])
    for architecture in ("parallel", "shared", "serial"):
        rtl = simulate_rtl(probe, inputs, architecture=architecture)
        np.testing.assert_array_equal(rtl["tau"], ref["tau"], err_msg=architecture)


def test_the_range_proof_bounds_the_root(probe):
    box, _proven = graph.intervals(graph.record(probe))
    g = graph.record(probe)
    roots = [n for n in g.nodes if n.kind == "sqrt"]
    assert len(roots) == 3
    box, _ = graph.intervals(g)
    clamped = next(n for n in roots if n.label == "root_clamped")
    assert box[(clamped.id, "y")] == (0, QFormat(5, 3).hi_int)


def test_a_backend_without_the_family_is_refused(probe):
    law = DatapathLaw(**{**probe.law.__dict__, "families": ("sqrt", "cordic")})
    with pytest.raises(TypeError, match="lacks the Ops families \\['cordic'\\]"):
        graph.record(replace(probe, law=law))


@pytest.mark.slow
@pytest.mark.ghdl
@pytest.mark.parametrize("architecture", ["parallel", "serial"])
def test_the_emitted_vhdl_and_verilog_take_the_root_bit_exactly(probe, tmp_path, architecture):
    """The converted root (a VHDL process and a Verilog always block with variables) in
    GHDL and Icarus, on 200 vectors of the integer model."""
    from hdl_gen.checks import ghdl, icarus
    from hdl_gen.checks.vectors import expected, write_vector_file
    from hdl_gen.rtl.convert import ENTITY, Design, convert
    from tests.conftest import require_ghdl

    require_ghdl()
    design = Design(probe, architecture, "multipliers", "runtime")
    inputs = make_inputs(probe, 200, seed=8)
    tau = expected(probe, inputs)["tau"]
    for hdl, check, bench, sources in (
            ("VHDL", ghdl, "testbench_vhdl", ["pck_myhdl_011.vhd", f"{ENTITY}.vhd"]),
            ("Verilog", icarus, "testbench_verilog", [f"{ENTITY}.v"])):
        folder = tmp_path / hdl
        folder.mkdir()
        report = convert(design, folder, hdl)
        write_vector_file(folder / "vectors.txt", inputs, tau)
        suffix = "vhd" if hdl == "VHDL" else "v"
        (folder / f"tb_{ENTITY}.{suffix}").write_text(getattr(check, bench)(
            probe, ENTITY, latency=report["latency_cycles"],
            interval=report["initiation_interval_cycles"]))
        result = check.run_testbench(folder, ENTITY, sources, f"tb_{ENTITY}.{suffix}")
        assert result.ran and result.mismatches == 0 and result.passed, (hdl, result)
