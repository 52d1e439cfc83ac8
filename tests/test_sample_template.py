"""Monte Carlo samples built from their group's first one (pumactl.batch.template): the
same runs, run ids and batch keys as a full build of every run, in a tenth of the time."""

from __future__ import annotations

import numpy as np
import pytest

from pumactl.batch import plan
from pumactl.spec.schema import batch_key
from tests.conftest import CONFIGS

SHIPPED_SWEEPS = sorted((CONFIGS / "sweeps").glob("*.yaml"))


def _same_plans(fast: plan.SweepPlan, full: plan.SweepPlan) -> None:
    assert len(fast.runs) == len(full.runs)
    for a, b in zip(fast.runs, full.runs, strict=True):
        assert a.scenario == b.scenario, a.index
        assert a.run_id == b.run_id == plan.run_id(b.scenario), a.index
        assert batch_key(a.scenario) == batch_key(b.scenario), a.index
        assert (a.index, a.group, a.sample, a.values) == (b.index, b.group, b.sample, b.values)


@pytest.mark.parametrize("spec", SHIPPED_SWEEPS, ids=lambda p: p.stem)
def test_every_shipped_sweep_expands_as_the_full_build_does(spec):
    _same_plans(plan.load(spec, max_samples=12), plan.load(spec, max_samples=12, fast=False))


def test_a_grid_with_samples_initial_states_and_a_fuzzy_law_expands_the_same(tmp_path):
    spec = tmp_path / "mix.yaml"
    spec.write_text(
        f"name: mix\nbase: {CONFIGS / 'fuzzy_smc.yaml'}\nset: {{sim.duration: 0.5}}\n"
        "grid: {controller.W: [10, 30], controller.lambda: [[3, 6, 6], 5]}\n"
        "monte_carlo: {samples: 9, seed: 4, plant: true, noise: true, plant_fraction: 0.5,\n"
        "              q0: {low: [-0.2, -0.2, -0.2], high: [0.2, 0.2, 0.2]}}\n")
    fast, full = plan.load(spec), plan.load(spec, fast=False)
    _same_plans(fast, full)
    assert len({r.run_id for r in fast.runs}) == 36


def test_monte_carlo_draws_are_each_samples_own_default_rng_stream():
    """The draws are those of default_rng([seed, sample]) (what every earlier sweep folder
    holds), so a resumed sweep finds its runs."""
    from pumactl.spec import MonteCarloSpec

    mc = MonteCarloSpec(samples=300, seed=7, plant=True, noise=True,
                        q0={"low": [-1.0, -0.5, 0.0], "high": [1.0, 0.5, 0.25]})
    for sample in range(300):
        rng = np.random.default_rng([7, sample])
        plant_seed, noise_seed = (int(x) for x in rng.integers(0, 2**31, size=2))
        q0 = np.array([-1.0, -0.5, 0.0]) + np.array([2.0, 1.0, 0.25]) * rng.uniform(size=3)
        draws = plan.monte_carlo_draws(mc, sample)
        assert draws["plant.uncertainty.seed"] == plant_seed and draws["seed"] == noise_seed
        assert draws["sim.q0"] == [float(x) for x in q0]


def test_a_sample_the_template_cannot_take_goes_through_the_full_build():
    from pumactl.batch.template import SampleTemplate
    from pumactl.spec import ConfigError, from_dict, read_yaml

    data = read_yaml(CONFIGS / "step_noise.yaml")
    first = from_dict({**data, "seed": 1}, "first")
    template = SampleTemplate(data, first, {"seed": 1})
    assert template.make({"seed": 5}, "x").seed == 5
    with pytest.raises(ConfigError) as err:   # the full build's own message
        template.make({"seed": -3}, "the spec (run 2)")
    assert "the spec (run 2)" in str(err.value) and "seed" in str(err.value)
