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
