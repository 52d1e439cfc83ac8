"""The fixed-point spec and the integer model's arithmetic (hdl_gen.design.fixed,
hdl_gen.bittrue.model)."""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hdl_gen.bittrue.model import Fx, IntegerDatapath, NumpyOps, Registers
from hdl_gen.design.datapath import Narrowing
from hdl_gen.design.fixed import QFormat, from_scenario
from pumactl import control as controllers
from pumactl.plant import Puma560
from pumactl.spec import load
from pumactl.spec.errors import ConfigError
from tests.conftest import CONFIGS

FPGA = CONFIGS / "fpga.yaml"


def spec_for(*overrides):
    return from_scenario(load(FPGA, list(overrides)))


def test_formats_come_from_the_configured_ranges():
    spec = spec_for("hdl.ranges.q=4.0", "hdl.ranges.tau=256.0")
    f = spec.formats
    # the rule: the largest frac with bound * 2^frac <= 2^17 - 1 (18 bits)
    for fmt in f.values():
        assert fmt.width == 18
        assert fmt.hi_int <= fmt.max_int
    assert f["q"].frac == 14 and f["q"].max_value >= 4.0 - f["q"].lsb
    assert f["q"].frac == 14           # 4 rad: 4 * 2^15 = 2^17 does not fit, 4 * 2^14 does
    assert f["tau"].frac == 8          # 256 N m: 256 * 2^9 = 2^17 does not fit
    assert f["sat"].hi_int == 1 << f["sat"].frac  # sat clamps at exactly 1
    assert f["w"].lo_int == 0
    # data1 gains are exact in their registers
    assert np.allclose(spec.gain_values["lambda"], [3, 6, 6])
    assert np.allclose(spec.gain_values["inv_phi"], 10)


def test_widths_override_one_signal():
    spec = spec_for("hdl.widths={theta: 24}")
    assert spec.formats["theta"].width == 24 and spec.formats["tau"].width == 18


def test_a_word_length_too_small_is_rejected_with_the_bits_needed():
    with pytest.raises(ConfigError) as err:
        load(FPGA, ["controller.arithmetic=fixed", "hdl.word_length=10",
                           "hdl.ranges.tau=256.0", "hdl.ranges.qdd_raw=1024.0"])
    message = str(err.value)
    # 256 N m with 4 fraction bits is the code 4096: 13 bits and a sign
    assert "hdl.word_length: 10 bits is too small for signal 'tau'" in message
    assert "it needs 14 bits for 4 fraction bits" in message
    assert "qdd_raw needs 16" in message  # 1024 * 16 = 2^14: 15 bits and a sign


def test_a_gain_above_its_register_is_rejected():
    with pytest.raises(ConfigError, match=r"hdl.gain_ranges.lambda.*reaches 100"):
        load(FPGA, ["controller.arithmetic=fixed", "controller.lambda=100"])


def test_fixed_needs_the_model_free_law():
    with pytest.raises(ConfigError, match="model_free"):
        load(FPGA, ["controller.arithmetic=fixed", "controller.model_free=false"])


@given(st.floats(-1e3, 1e3, allow_nan=False), st.integers(4, 31), st.integers(-4, 20))
def test_quantize_rounds_half_up_and_saturates(x, width, frac):
    fmt = QFormat(width, frac)
    code, hit = fmt.quantize(x)
    exact = Fraction(x) * Fraction(2) ** frac
    rounded = int(np.floor(exact + Fraction(1, 2)))
    expected = min(max(rounded, fmt.lo_int), fmt.hi_int)
    assert int(code) == expected
    assert bool(hit) == (expected != rounded)


@given(st.integers(-(1 << 40), 1 << 40), st.integers(-8, 30))
def test_narrowing_is_exact_rounding_then_clamp(x, shift):
    """The model's narrowing equals round-half-up of x / 2^shift, clamped (no wrap)."""
    spec = spec_for()
    ops = NumpyOps(spec, Registers(spec, 1), {}, {}, {})
    fmt = QFormat(18, 0)
    out = ops._narrow(np.array([[x, 0, 0]], dtype=np.int64), Narrowing(shift, -1000, 1000), fmt,
                      "t")
    exact = Fraction(x) / Fraction(2) ** shift
    expected = min(max(int(np.floor(exact + Fraction(1, 2))), -1000), 1000)
    assert int(out.value[0, 0]) == expected
    assert isinstance(out, Fx)


@given(st.integers(-(1 << 40), 1 << 40), st.integers(-8, 30))
def test_floor_narrowing_truncates_then_clamps(x, shift):
    """``hdl.rounding: floor``: the model's narrowing is floor(x / 2^shift), clamped."""
    spec = spec_for("hdl.rounding=floor")
    ops = NumpyOps(spec, Registers(spec, 1), {}, {}, {})
    assert ops.floor
    out = ops._narrow(np.array([[x, 0, 0]], dtype=np.int64),
                      ops._narrowing(shift, QFormat(18, 0)), QFormat(18, 0), "t")
    exact = Fraction(x) / Fraction(2) ** shift
    assert int(out.value[0, 0]) == min(max(int(np.floor(exact)), -(2**17 - 1)), 2**17 - 1)


def test_every_intermediate_fits_int64_and_31_bit_words_are_accepted():
    spec = spec_for("hdl.word_length=31", "hdl.gain_word_length=31")
    dp = IntegerDatapath(spec, 2)
    codes = {k: np.full((2, 3), spec.formats[f].max_int, dtype=np.int64)
             for k, f in {"q": "q", "q_d": "q", "qd": "qd", "qd_d": "qd", "qdd_d": "qdd"}.items()}
    codes["q_d"] = -codes["q_d"]
    out = dp.sample(codes)
    assert np.all(np.abs(out["tau"]) <= spec.formats["tau"].max_int)
    with pytest.raises(ConfigError, match="at most 31"):
        spec_for("hdl.word_length=32")


def test_the_model_runs_a_batch_like_single_runs():
    from hdl_gen.checks.vectors import make_inputs

    spec = spec_for()
    a, b = make_inputs(spec, 50, seed=1), make_inputs(spec, 50, seed=2)
    batch = IntegerDatapath(spec, 2)
    singles = [IntegerDatapath(spec, 1), IntegerDatapath(spec, 1)]
    for k in range(50):
        both = {n: np.stack([a[n][k], b[n][k]]) for n in a}
        out = batch.sample(both)
        for i, inputs in enumerate((a, b)):
            one = singles[i].sample({n: inputs[n][k][None] for n in inputs})
            assert np.array_equal(out["tau"][i], one["tau"][0])


def test_spec_is_the_single_source_for_the_report():
    spec = spec_for()
    described = spec.describe()
    assert described["signals"]["tau"]["width"] == spec.formats["tau"].width
    assert described["gains"]["lambda"]["codes"] == spec.gains["lambda"].tolist()
    changed = dataclasses.replace(spec, formats={**spec.formats, "tau": QFormat(20, 11)})
    assert changed.describe()["signals"]["tau"]["width"] == 20


# The default design in the fast loop; the variants, each a few seconds of numba compiling
# the code generated for it, in the whole suite.
_VARIANT = pytest.mark.slow


@pytest.mark.parametrize("overrides", [
    [], pytest.param(["controller.estimators=[]"], marks=_VARIANT),
    pytest.param(["controller.velocity=difference", "controller.estimators=[F1, F3]"],
                 marks=_VARIANT),
    pytest.param(["hdl.widths={theta: 24}", "hdl.word_length=20"], marks=_VARIANT),
    pytest.param(["hdl.rounding=floor", "controller.estimators=[F2]"], marks=_VARIANT)])
def test_the_compiled_model_is_the_numpy_model_bit_for_bit(overrides):
    """The numba code generated from the op graph against the numpy reference: every
    torque, s, register and clamp count, over the adversarial vector set."""
    from hdl_gen.bittrue import compiled_model
    from hdl_gen.checks.vectors import make_inputs

    if compiled_model.numba is None:
        pytest.skip("numba not installed")
    spec = spec_for(*overrides)
    inputs = make_inputs(spec, 10_000, seed=11)
    n = 10  # ten runs side by side: the batch axis too
    ref = IntegerDatapath(spec, n)
    fast = IntegerDatapath(spec, n, engine="numba")
    for k in range(0, 10_000, n):
        step = {name: inputs[name][k:k + n] for name in inputs}
        a, b = ref.sample(step), fast.sample(step)
        assert np.array_equal(a["tau"], b["tau"]) and np.array_equal(a["s"], b["s"])
    assert fast._compiled  # it did run the compiled code
    for name, value in ref.registers.state.items():
        assert np.array_equal(value, fast.registers.state[name])
    for bank, value in ref.registers.theta.items():
        assert np.array_equal(value, fast.registers.theta[bank])
    assert ref.saturations.keys() == fast.saturations.keys()
    for label, count in ref.saturations.items():
        assert np.array_equal(count, fast.saturations[label]), label
    assert sum(int(v.sum()) for v in ref.saturations.values()) > 0


@pytest.mark.parametrize("overrides", [[], ["controller.tuning.enabled=true"]])
def test_the_controllers_compiled_input_path_is_the_reference(overrides):
    """FixedPointController quantises its real inputs in compiled code; the numpy path
    (Fx.quantize, then the numpy model) must give the same bits: outputs, registers, and
    every clamp count, inputs included, for values past the formats, inf and NaN."""
    from hdl_gen.bittrue import compiled_model

    if compiled_model.numba is None:
        pytest.skip("numba not installed")
    scenario = load(FPGA, ["controller.arithmetic=fixed", *overrides])
    ctrls = {}
    for engine in ("numba", "numpy"):
        ctrl = controllers.make(scenario.controller, Puma560(), sections=scenario.extensions)
        ctrl.datapath.engine = engine
        ctrl.reset(4)
        ctrls[engine] = ctrl
    rng = np.random.default_rng(5)
    for k in range(400):
        scale = 50.0 if k % 7 == 0 else 1.0  # now and then far past every format
        q, qd = rng.normal(0, scale, (4, 3)), rng.normal(0, 3 * scale, (4, 3))
        q_d, qd_d, qdd_d = rng.normal(0, 1, 3), rng.normal(0, 2, 3), rng.normal(0, 50, 3)
        if k == 100:
            q[0, 1], qd[2, 0] = np.inf, np.nan
        outs = [c.step(k / 1000, q, qd, q_d, qd_d, qdd_d) for c in ctrls.values()]
        assert np.array_equal(outs[0].tau, outs[1].tau) and np.array_equal(outs[0].s, outs[1].s)
    fast, ref = ctrls["numba"], ctrls["numpy"]
    assert fast.datapath._compiled and fast._hits.sum() > 0  # it ran, and inputs clamped
    a, b = fast.saturation_counts(), ref.saturation_counts()
    assert a.keys() == b.keys()
    for label, count in b.items():
        assert np.array_equal(np.asarray(a[label]), np.asarray(count)), label


@pytest.mark.slow  # compiles two designs' loops (cached after the first process)
@pytest.mark.parametrize("overrides", [
    [],                                                        # the default design
    ["controller.tuning.enabled=true", "controller.tuning.rate=100",
     "controller.velocity=difference", "controller.estimators=[F1]",
     "disturbance.inject=position", "disturbance.relative_amplitude=0.002",
     "plant.uncertainty.mode=uniform", "plant.uncertainty.fraction=1.0"],
])
def test_the_compiled_loop_closes_the_loop_as_the_numpy_model_does(overrides):
    """The whole closed loop compiled with the generated datapath (hdl_gen.bittrue.compiled_loop)
    against the Python loop around the numpy integer model, the reference: the same
    torques, s, states and theta norms, bit for bit, the same clamp counts and the same
    range extremes (hdl-ranges), for a batch of two and for one run alone. The variants
    cover lambda tuning written through the gain register, the velocity difference,
    and noise on the position."""
    from dataclasses import replace

    from pumactl.batch import runner
    from pumactl.sim import engine as engine_mod
    from pumactl.sim.loop import simulate

    scenario = load(FPGA, ["controller.arithmetic=fixed", "sim.duration=0.4",
                           "disturbance={type: band_limited_noise, sample_time: 0.1, "
                           "relative_amplitude: 0.4}", *overrides])
    for batch in ([scenario, replace(scenario, seed=3)], [replace(scenario, seed=5)]):
        results, counts, extremes, registers = {}, {}, {}, {}
        for engine in ("numba", "numpy"):
            setup = runner.build_batch(batch)
            setup.controller.datapath.engine = engine
            setup.controller.datapath.extremes = {}  # what hdl-ranges records
            assert (engine_mod.own_loop(setup.controller) is not None) == (engine == "numba")
            results[engine] = simulate(setup.plant, setup.controller, setup.reference,
                                       setup.disturbance, setup.settings, setup.q0,
                                       setup.qd0, setup.torque_limit)
            counts[engine] = setup.controller.saturation_counts()
            extremes[engine] = setup.controller.datapath.extremes
            regs = setup.controller.datapath.registers  # the datapath's state at the end
            registers[engine] = {**{f"theta {k}": np.array(v) for k, v in regs.theta.items()},
                                 **{k: np.array(v) for k, v in regs.state.items()}}
        a, b = results["numba"], results["numpy"]
        assert extremes["numba"] == extremes["numpy"] and len(extremes["numpy"]) > 20
        assert registers["numba"].keys() == registers["numpy"].keys()
        for name, value in registers["numpy"].items():
            assert np.array_equal(registers["numba"][name], value), name
        for name in ("q", "qd", "tau", "s"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.extras.keys() == b.extras.keys()
        for name in a.extras:  # a signal for the figures: summed in another order
            np.testing.assert_allclose(a.extras[name], b.extras[name], rtol=1e-12)
        assert counts["numba"].keys() == counts["numpy"].keys()
        for label, count in counts["numpy"].items():
            assert np.array_equal(np.asarray(counts["numba"][label]), np.asarray(count)), \
                label
        assert sum(int(np.sum(c)) for c in counts["numpy"].values()) > 0  # clamps happened
