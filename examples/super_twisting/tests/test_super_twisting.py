"""The super-twisting plugin: registered, run in both engines, swept and tuned."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# the README's test command installs the example (pip install -e examples/super_twisting)
pytest.importorskip("pumactl_super_twisting", reason="the example plugin is not installed")
from pumactl_super_twisting import SuperTwistingSpec  # noqa: E402

from pumactl import spec
from pumactl.batch import runner
from pumactl.spec import registry
from pumactl.testing import assert_kernel_matches

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")
HERE = Path(__file__).resolve().parents[1] / "pumactl_super_twisting"  # its scenarios


def scenario(duration=1.0, **controller):
    return spec.from_dict({"controller": {"type": "super_twisting", **controller},
                           "sim": {"duration": duration},
                           "disturbance": {"type": "band_limited_noise"}})


def test_it_is_registered_as_the_core_laws_are():
    kinds = registry.controller_types()
    assert kinds["super_twisting"].spec is SuperTwistingSpec
    assert list(kinds)[0] == "boundary_layer"  # the core's default stays the default
    assert isinstance(scenario().controller, SuperTwistingSpec)


def test_bad_gains_are_refused_by_key():
    with pytest.raises(spec.ConfigError, match=r"controller\.k1"):
        spec.from_dict({"controller": {"type": "super_twisting", "k1": -1.0}}, "x.yaml")


def test_the_kernel_law_is_the_numpy_law():
    """Held as the core's laws are, to 1e-9 rather than 1e-12: the two loops' plants
    agree to the last bit or two, not in it (1e-18 rad from the first sample on), and
    |s|^(1/2) has an unbounded slope at s = 0, so k1 |s|^(1/2) turns a 1e-16 difference of an s near
    1e-12 into 1e-10 N m (measured: 4.5e-10 of 43 N m, once in 3,003 samples)."""
    tight = 1e-9
    assert_kernel_matches([scenario(), scenario(k1=[30, 50, 20], **{"lambda": [5, 8, 8]})],
                          tight)
    assert_kernel_matches([scenario(velocity="difference")], tight)
    assert_kernel_matches([scenario(tuning={"enabled": True})], tight)


def test_it_tracks_the_step_with_noise():
    result = runner.run_scenario(scenario(2.0, **{"lambda": [5, 8, 8]})).result
    err = result.q[-1, 0] - result.q_d[-1]
    assert result.status[0] == "ok"
    assert np.all(np.abs(err) < 0.005), err


def pumactl(*args, cwd):
    return subprocess.run([sys.executable, "-m", "pumactl", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=600, check=False)


@pytest.mark.slow  # four commands, each a fresh process (about 8 s)
def test_run_sweep_tune_and_validate_take_it_from_the_command_line(tmp_path):
    """What a user types, with the plugin installed: run, validate, sweep and tune."""
    run = pumactl("run", HERE / "step.yaml", "--out", tmp_path / "runs", "--no-plots",
                  cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "status: ok" in run.stdout
    check = pumactl("validate", HERE / "step.yaml", cwd=tmp_path)
    assert check.returncode == 0 and "super_twisting" in check.stdout, check.stdout
    sweep = pumactl("sweep", HERE / "sweep.yaml", "--out", tmp_path / "sweep", "--no-plots",
                    "--no-progress", cwd=tmp_path)
    assert sweep.returncode == 0, sweep.stdout + sweep.stderr
    assert (tmp_path / "sweep" / "summary.csv").read_text().count("\n") == 7  # 6 runs
    tune = pumactl("tune", HERE / "tune.yaml", "--out", tmp_path / "tune", "--no-plots",
                   cwd=tmp_path)
    assert tune.returncode == 0, tune.stdout + tune.stderr
    best = spec.load(tmp_path / "tune" / "best.yaml")
    assert isinstance(best.controller, SuperTwistingSpec)


# --- the hardware law: the bit-true datapath in the closed loop, and the export

def fixed_and_float(**changes):
    base = {"controller": {"type": "super_twisting", "lambda": [5, 8, 8]},
            "sim": {"duration": 2.0}, **changes}
    runs = {}
    for arithmetic in ("fixed", "float"):
        data = {**base, "controller": {**base["controller"], "arithmetic": arithmetic}}
        runs[arithmetic] = runner.run_scenario(spec.from_dict(data))
    return runs["fixed"], runs["float"]


def test_the_fixed_point_run_tracks_as_the_float_one_within_one_percent():
    """On the step (no noise): the overall and every joint's RMS tracking error of the
    bit-true datapath within 1 % of the float law's (measured: 0.0005 % and 0.04 %)."""
    fixed, flt = fixed_and_float()
    assert fixed.result.status[0] == flt.result.status[0] == "ok"
    np.testing.assert_allclose(fixed.metrics.rms_error, flt.metrics.rms_error, rtol=0.01)
    np.testing.assert_allclose(fixed.metrics.joints["rms_error"], flt.metrics.joints[
        "rms_error"], rtol=0.01)
    assert type(fixed.setup.controller).__name__ == "FixedPointController"
    # the sign is a clamp by design, not a saturation; nothing else clamps here
    assert not any(np.sum(v) for v in fixed.setup.controller.saturation_counts().values())


def test_the_compiled_fixed_point_loop_is_the_numpy_integer_model_bit_for_bit():
    """The whole closed loop compiled with the generated datapath against the Python loop
    around the numpy integer model (the same compiled plant): the same torques, s and
    states bit for bit, the same clamp counts and range extremes (hdl-ranges), with noise
    and lambda tuning written through the gain register."""
    from pumactl.sim import engine as engine_mod
    from pumactl.sim.loop import simulate

    data = {"controller": {"type": "super_twisting", "lambda": [5, 8, 8],
                           "arithmetic": "fixed", "tuning": {"enabled": True, "rate": 100}},
            "sim": {"duration": 0.5}, "disturbance": {"type": "band_limited_noise"}}
    batch = [spec.from_dict(data), spec.from_dict({**data, "seed": 3})]
    out = {}
    for engine in ("numba", "numpy"):
        setup = runner.build_batch(batch)
        setup.controller.datapath.engine = engine
        setup.controller.datapath.extremes = {}
        assert (engine_mod.own_loop(setup.controller) is not None) == (engine == "numba")
        result = simulate(setup.plant, setup.controller, setup.reference, setup.disturbance,
                          setup.settings, setup.q0, setup.qd0, setup.torque_limit)
        out[engine] = (result, setup.controller.saturation_counts(),
                       setup.controller.datapath.extremes,
                       dict(setup.controller.datapath.registers.state))
    (a, ca, ea, ra), (b, cb, eb, rb) = out["numba"], out["numpy"]
    for name in ("q", "qd", "tau", "s"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert ea == eb and len(eb) > 5
    assert ra.keys() == rb.keys() == {"v"}
    np.testing.assert_array_equal(ra["v"], rb["v"])
    assert ca.keys() == cb.keys()
    for label in ca:
        np.testing.assert_array_equal(np.asarray(ca[label]), np.asarray(cb[label]))


def test_the_fpga_side_refuses_what_the_datapath_does_not_hold():
    with pytest.raises(spec.ConfigError, match="controller.velocity: the super-twisting "
                       "datapath takes the measured velocity"):
        spec.from_dict({"controller": {"type": "super_twisting", "arithmetic": "fixed",
                                       "velocity": "difference"}}, "x.yaml")


@pytest.mark.slow  # the whole export, one placer seed, 300 vectors (about 1.5 min)
def test_it_exports_bit_exact_proven_and_routed(tmp_path):
    import json

    out = tmp_path / "fpga"
    done = pumactl("export-vhdl", HERE / "fpga.yaml", "--out", out, "--vectors", 300,
                   "--set", "hdl.route.seeds=1", cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    checks = manifest["checks"]
    assert checks["ghdl"]["mismatches"] == 0 and checks["ghdl"]["vectors"] == 300
    assert checks["icarus"]["mismatches"] == 0
    assert "proven for every input" in done.stdout
    assert "routed on the LFE5U-85F" in done.stdout and "fits the XA3S1600E: yes" in \
        done.stdout


@pytest.mark.slow  # two Monte Carlos of 8 runs in the integer model
def test_hdl_ranges_proposes_its_formats(tmp_path):
    done = pumactl("hdl-ranges", HERE / "fpga.yaml", "--sweep", HERE / "ranges_sweep.yaml",
                   "--out", tmp_path / "ranges", cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    text = (tmp_path / "ranges" / "ranges.md").read_text()
    assert "| s |" in text and "| tau |" in text
