"""From a validated Scenario to a finished simulation: build the pieces, run, measure.

This is the library entry point that the CLI calls; it does no I/O.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pumactl import controllers, disturbances, trajectories
from pumactl.config import Scenario, Uncertainty
from pumactl.controllers.base import Controller
from pumactl.disturbances import Disturbance
from pumactl.metrics import Metrics, compute
from pumactl.plant.params import Puma560Params, corner, scaled, uniform_in_box
from pumactl.plant.puma560 import Puma560
from pumactl.seeds import STREAM_MODEL, STREAM_PLANT, rng
from pumactl.simulate import SimResult, SimSettings, sample_times, simulate
from pumactl.trajectories import Reference, Trajectory


def resolve_params(unc: Uncertainty, seed: int, stream: int,
                   plant_params: Puma560Params | None = None) -> Puma560Params:
    """The constants an :class:`Uncertainty` spec describes.

    ``plant_params`` is what ``mode: plant`` copies (the controller knows the
    true plant). ``overrides`` are applied last, as exact values.
    """
    if unc.mode == "nominal":
        params = Puma560Params.nominal()
    elif unc.mode == "uniform":
        params = uniform_in_box(rng(seed if unc.seed is None else unc.seed, stream),
                                fraction=unc.fraction)
    elif unc.mode == "corner":
        params = corner(unc.corner, fraction=unc.fraction)
    elif unc.mode == "scale":
        params = scaled(unc.scale)
    elif unc.mode == "plant":
        if plant_params is None:
            raise ValueError("mode 'plant' needs the plant's parameters")
        params = plant_params
    else:  # the schema's Literal makes this unreachable from a config
        raise ValueError(f"unknown uncertainty mode {unc.mode!r}")
    return params.with_overrides(unc.overrides) if unc.overrides else params


@dataclass(frozen=True)
class RunSetup:
    """Every object a simulation of one scenario needs."""

    plant: Puma560
    model: Puma560
    controller: Controller
    trajectory: Trajectory
    reference: Reference
    disturbance: Disturbance
    settings: SimSettings
    q0: np.ndarray         # (1, 3) rad
    qd0: np.ndarray        # (1, 3) rad/s
    torque_limit: np.ndarray | None


def build(scenario: Scenario) -> RunSetup:
    """Construct plant, controller model, controller, reference and disturbance."""
    ps = scenario.plant
    plant_params = resolve_params(ps.uncertainty, scenario.seed, STREAM_PLANT)
    plant = Puma560(plant_params, viscous=np.array(ps.viscous), coulomb=np.array(ps.coulomb),
                    coulomb_velocity=ps.coulomb_velocity)
    cs = scenario.controller
    model_params = resolve_params(cs.model, scenario.seed, STREAM_MODEL, plant_params)
    model = Puma560(model_params)
    controller = controllers.make(cs, model)

    t = sample_times(scenario.sim.duration, cs.rate)
    trajectory = trajectories.make(scenario.trajectory)
    reference = trajectory.sample(t)
    disturbance = disturbances.make(scenario.disturbance, t, [scenario.seed],
                                    trajectory.excursion())
    sim = scenario.sim
    settings = SimSettings(duration=sim.duration, integrator=sim.integrator,
                           substeps=sim.substeps, rtol=sim.rtol, atol=sim.atol,
                           max_abs_q=sim.max_abs_q, max_abs_qd=sim.max_abs_qd)
    q0 = trajectory.initial if sim.q0 is None else np.array(sim.q0)
    limit = None if ps.torque_limit is None else np.array(ps.torque_limit)
    return RunSetup(plant, model, controller, trajectory, reference, disturbance, settings,
                    q0[None, :].astype(float), np.array(sim.qd0, dtype=float)[None, :], limit)


@dataclass(frozen=True)
class RunOutcome:
    """A finished run: its setup, signals, metrics and wall time (s)."""

    scenario: Scenario
    setup: RunSetup
    result: SimResult
    metrics: Metrics
    sim_wall_time: float


def run_scenario(scenario: Scenario) -> RunOutcome:
    """Simulate one scenario and compute its metrics."""
    setup = build(scenario)
    start = time.perf_counter()
    result = simulate(setup.plant, setup.controller, setup.reference, setup.disturbance,
                      setup.settings, setup.q0, setup.qd0, setup.torque_limit)
    wall = time.perf_counter() - start
    metrics = compute(result, scenario.metrics, setup.trajectory.step)
    return RunOutcome(scenario, setup, result, metrics, wall)
