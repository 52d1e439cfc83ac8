"""Closed loop in fixed point against floating point (controller.arithmetic)."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl import spec
from pumactl.batch import runner
from tests.conftest import CONFIGS

NOISE = ["disturbance.type=band_limited_noise", "disturbance.sample_time=0.1",
         "disturbance.relative_amplitude=0.4", "disturbance.amplitude=37.2"]

pytestmark = pytest.mark.slow  # 10 s closed loops in the numpy integer model


@pytest.mark.parametrize("scenario", ["step", "step_noise"])
def test_fixed_point_tracks_like_float(scenario):
    extra = NOISE if scenario == "step_noise" else []
    rms = {}
    for arithmetic in ("float", "fixed"):
        sc = spec.load(CONFIGS / "fpga.yaml", [*extra, f"controller.arithmetic={arithmetic}"])
        out = runner.run_scenario(sc)
        assert out.metrics.status[0] == "ok"
        rms[arithmetic] = float(out.metrics.rms_error[0])
        if arithmetic == "fixed":
            counts = out.setup.controller.saturation_counts()
            assert counts["tau"].sum() == 0  # the torque never clamps on these scenarios
    # the budget: within 5 % of float, or 1e-4 rad, whichever is larger
    assert abs(rms["fixed"] - rms["float"]) <= max(0.05 * rms["float"], 1e-4)


def test_fixed_point_batch_equals_single_runs():
    scs = [spec.load(CONFIGS / "fpga.yaml", ["controller.arithmetic=fixed", "sim.duration=0.5",
                                               f"controller.KD={kd}"]) for kd in (20, 30)]
    batch = runner.run_batch(scs)
    for i, sc in enumerate(scs):
        one = runner.run_scenario(sc)
        assert np.array_equal(batch.result.tau[:, i], one.result.tau[:, 0])
