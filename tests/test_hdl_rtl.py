"""The MyHDL RTL against the integer model, bit for bit (hdl_gen.rtl.ops, hdl_gen.checks.verify)."""

from __future__ import annotations

import numpy as np
import pytest

from hdl_gen.checks.vectors import expected, make_inputs
from hdl_gen.checks.verify import simulate_rtl
from hdl_gen.design.fixed import from_scenario
from pumactl.spec import load
from tests.conftest import CONFIGS

pytestmark = pytest.mark.slow  # MyHDL simulates in pure Python: minutes


def spec_for(*overrides):
    return from_scenario(load(CONFIGS / "fpga.yaml", list(overrides)))


def test_the_full_controller_matches_the_model_on_10000_vectors():
    """The 10,000 vectors exercise what they claim; the shared datapath runs the first
    150 of them here (the export default, serial, runs 200 in MyHDL in
    tests/test_hdl_serial.py and 1,500 in GHDL), every architecture below."""
    spec = spec_for()
    inputs = make_inputs(spec, 10_000, seed=11)
    want = expected(spec, inputs)
    # the vectors exercise what they claim: clamping in the datapath, both signs of s
    assert want["saturations"]["tau"] > 0 and want["saturations"]["sat"] > 0
    assert want["saturations"]["q.d"] > 0  # q outside the fuzzy universe
    s = want["s"]
    assert np.count_nonzero(np.diff(np.sign(s), axis=0)) > 1000
    first = {name: v[:150] for name, v in inputs.items()}
    got = simulate_rtl(spec, first, architecture="shared", pipeline="multipliers",
                       gains="runtime")
    assert np.array_equal(got["tau"], want["tau"][:150])


# The two ends of the pipeline options on the shared datapath (none and deep; the
# 10,000-vector test above runs "multipliers"): each takes MyHDL 20 s alone and up to
# 100 s in CI to elaborate, and "all" adds no structure the two ends lack. The parallel
# full controller (141 multipliers, not the default) takes minutes; the SMC-only
# parallel datapath runs below, and its handshake is proven (tests/test_hdl_proof.py).
@pytest.mark.parametrize(("architecture", "pipeline"), [("shared", "none"), ("shared", "deep")])
def test_every_architecture_matches_the_model(architecture, pipeline):
    spec = spec_for()
    inputs = make_inputs(spec, 60, seed=3)
    got = simulate_rtl(spec, inputs, architecture=architecture, pipeline=pipeline,
                       gains="runtime")
    assert np.array_equal(got["tau"], expected(spec, inputs)["tau"])


@pytest.mark.parametrize(("overrides", "architecture"), [
    (["controller.estimators=[]"], "parallel"),                    # SMC-only datapath
    (["controller.estimators=[]"], "shared"),
    (["controller.velocity=difference", "controller.estimators=[F1]"], "shared"),
    (["hdl.word_length=14", "hdl.gain_word_length=14", "controller.estimators=[F2]"], "shared"),
    (["hdl.word_length=24", "hdl.gain_word_length=20"], "shared"),
    (["hdl.widths={theta: 24}", "controller.estimators=[F3]"], "shared"),
])
def test_variants_with_constant_gains_match_the_model(overrides, architecture):
    spec = spec_for(*overrides)
    inputs = make_inputs(spec, 300, seed=5)
    got = simulate_rtl(spec, inputs, architecture=architecture, pipeline="multipliers",
                       gains="constant")
    assert np.array_equal(got["tau"], expected(spec, inputs)["tau"])


@pytest.mark.parametrize("architecture", ["parallel", "shared"])
def test_gains_written_through_the_port_take_effect(architecture):
    """Online tuning in hardware: K_D of joint 2 and lambda of joint 3 rewritten after reset."""
    from hdl_gen.bittrue.model import IntegerDatapath
    from hdl_gen.design.fixed import GAINS

    spec = spec_for("controller.estimators=[]")
    inputs = make_inputs(spec, 40, seed=9)
    gains = {k: v.copy() for k, v in spec.gains.items()}
    gains["KD"][1] += 1000
    gains["lambda"][2] -= 777
    index = list(GAINS)
    writes = [(4 * index.index("KD") + 1, int(gains["KD"][1])),
              (4 * index.index("lambda") + 2, int(gains["lambda"][2]))]
    model = IntegerDatapath(spec, 1, gains)
    want = np.array([model.sample({n: inputs[n][k][None] for n in inputs})["tau"][0]
                     for k in range(40)])
    got = simulate_rtl(spec, inputs, gain_writes=writes, architecture=architecture)
    assert np.array_equal(got["tau"], want)
    assert not np.array_equal(want, expected(spec, inputs)["tau"])  # the writes mattered
