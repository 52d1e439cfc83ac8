"""Streaming metrics: the compiled loop's accumulators against the numpy reference, the
same bits from every path, and no per-sample array when no series is kept."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from pumactl import spec
from pumactl.analysis.metrics import compute, compute_reference
from pumactl.batch import runner
from pumactl.sim import kernel

from .conftest import CONFIGS
from .test_batch import variants

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba is not installed")


def assert_metrics_close(streamed, reference, rtol=1e-12):
    """Sums run in another order (sequential, not pairwise): equal to rounding. Counts,
    maxima, first and last crossings are exact; the HF torque RMS is the same function
    on the same window."""
    np.testing.assert_array_equal(streamed.status, reference.status)
    np.testing.assert_allclose(streamed.rms_error, reference.rms_error, rtol=rtol,
                               equal_nan=True)
    for name, ref in reference.joints.items():
        got = streamed.joints[name]
        np.testing.assert_array_equal(np.isnan(got), np.isnan(ref), err_msg=name)
        scale = np.nanmax(np.abs(ref)) if np.isfinite(ref).any() else 1.0
        np.testing.assert_allclose(got, ref, rtol=rtol, atol=rtol * scale, equal_nan=True,
                                   err_msg=name)


def scenarios_with_every_case():
    """Varied members, a divergence, a sine (no step metrics), a joint that does not move."""
    out = variants(2.0)
    wild = spec.resolved_dict(out[0])
    wild["controller"]["K"] = 1.0e7
    return [*out, spec.from_dict(wild)]


@pytest.mark.parametrize("change", [
    {},
    {"metrics": {"transient": 0.3, "cutoff": 20, "settling_band": 0.05, "s_deadband": 1e-3}},
    {"metrics": {"transient": 5.0}},  # no sample after the transient: NaN chattering metrics
])
def test_streamed_metrics_equal_the_numpy_reference(change):
    scenarios = [spec.from_dict({**spec.resolved_dict(s), **change}) if change else s
                 for s in scenarios_with_every_case()]
    out = runner.run_batch(scenarios)
    assert "diverged" in out.result.status
    assert out.result.measured is not None  # the kernel accumulated them while running
    reference = compute_reference(out.result, scenarios[0].metrics, out.setup.step)
    assert_metrics_close(out.metrics, reference)


def test_a_sine_and_a_still_joint():
    sine = spec.from_dict({"trajectory": {"type": "sine", "amplitude": [0.3, 0.2, 0.1]},
                             "sim": {"duration": 1.0}})
    still = spec.from_dict({"trajectory": {"final": [1.0, 0.0, 1.0]}, "sim": {"duration": 1.0}})
    for s in (sine, still):
        out = runner.run_scenario(s)
        assert_metrics_close(out.metrics, compute_reference(out.result, s.metrics,
                                                            out.setup.step))


def test_the_hf_torque_rms_is_todays_value():
    """The choice: the loop keeps the torque for t >= transient (the window the spectrum
    needs, one block of runs at a time) and takes the same Hann spectrum as before; held to
    the reference over the whole recorded series, on the chattering classical SMC."""
    s = spec.from_dict({"controller": {"type": "smc"}, "sim": {"duration": 3.0},
                          "disturbance": {"type": "band_limited_noise"}})
    out = runner.run_scenario(s)
    ref = compute_reference(out.result, s.metrics, out.setup.step).joints["hf_torque_rms"]
    assert np.all(ref > 1.0)  # SMC chatters: a value worth holding
    np.testing.assert_allclose(out.metrics.joints["hf_torque_rms"], ref, rtol=1e-12)


def test_every_path_gives_the_same_bits():
    """In-loop accumulation, the compiled pass over the records, and a run without
    records: one arithmetic. A member's bits do not depend on its batch either."""
    scenarios = scenarios_with_every_case()
    recorded = runner.run_batch(scenarios)
    streamed_only = runner.run_batch(scenarios, keep_series=False)
    assert not streamed_only.result.has_series
    no_accumulators = type(recorded.result)(**{**recorded.result.__dict__, "measured": None})
    post_pass = compute(no_accumulators, scenarios[0].metrics, recorded.setup.step)
    for other in (streamed_only.metrics, post_pass):
        np.testing.assert_array_equal(other.rms_error, recorded.metrics.rms_error)
        for name, values in recorded.metrics.joints.items():
            np.testing.assert_array_equal(other.joints[name], values, err_msg=name)
    for i in (0, 3, len(scenarios) - 1):
        alone = runner.run_batch([scenarios[i]], keep_series=False)
        for name, values in recorded.metrics.joints.items():
            np.testing.assert_array_equal(alone.metrics.joints[name][0], values[i],
                                          err_msg=name)


@pytest.mark.slow  # a large batch, traced for its allocations
def test_a_batch_without_series_allocates_no_per_sample_array():
    """1,000 runs x 10 s at 1 kHz: one (T, N, 3) float array is 229 MiB. The batch's
    whole peak of traced allocations (setup, noise, the torque windows of the HF
    metric, its spectra) stays under a third of that, and under the issue's 300 MiB.
    (The windows are one block of lanes per thread: 2 x 128 runs x 0.2 MiB is 53 MiB;
    with blocks of 32 the peak was under a fifth.)"""
    base = spec.read_yaml(CONFIGS / "step_noise.yaml")
    scenarios = [spec.from_dict({**base, "seed": i}) for i in range(1000)]
    runner.run_batch(scenarios[:2], keep_series=False)  # load the kernel outside the trace
    per_sample = 10001 * 1000 * 3 * 8
    tracemalloc.start()
    try:
        out = runner.run_batch(scenarios, keep_series=False)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert (out.result.status == "ok").all()
    assert peak < per_sample / 3, f"peak {peak / 2**20:.1f} MiB"
    assert peak < 300 * 2**20
