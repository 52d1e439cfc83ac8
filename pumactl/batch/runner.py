"""From validated Scenarios to finished simulations: build the pieces, run, measure.

One scenario and a batch of N share one code path: :func:`build_batch` stacks
the members' plant constants, controller gains, references, noise and initial
states along a leading batch axis, and :func:`run_batch` simulates them in one
vectorised loop. Members of a batch must share what the loop itself is made of
(:func:`pumactl.spec.schema.batch_key`: every field the schema does not mark per run). No I/O here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pumactl import control as controllers
from pumactl.analysis.metrics import Metrics, compute
from pumactl.control.base import Controller
from pumactl.plant.chain import Chain
from pumactl.plant.params import Puma560Params, corner, scaled, uniform_in_box
from pumactl.plant.puma560 import Puma560
from pumactl.sim import SimResult, disturbances, sample_times, simulate, trajectories
from pumactl.sim.disturbances import Disturbance
from pumactl.sim.measure import metric_setup
from pumactl.sim.seeds import STREAM_MODEL, STREAM_PLANT, rng
from pumactl.sim.trajectories import Reference
from pumactl.spec import Scenario, SimSpec, Uncertainty, schema


def resolve_params(unc: Uncertainty, seed: int, stream: int,
                   plant_params: Puma560Params | None = None) -> Puma560Params:
    """The constants an :class:`Uncertainty` spec describes (shape (P,)).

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
    """Every object the simulation of a batch of N scenarios needs."""

    scenarios: tuple[Scenario, ...]
    plant: Puma560
    model: Puma560
    controller: Controller
    reference: Reference             # arrays (T, 3) when shared, else (T, N, 3)
    step: tuple | None               # (start (N, 3), final (N, 3), t0 (N,)) or None for a sine
    disturbance: Disturbance
    settings: SimSpec                # the first member's (shared by the batch)
    q0: np.ndarray                   # (N, 3) rad
    qd0: np.ndarray                  # (N, 3) rad/s
    torque_limit: np.ndarray | None  # (N, 3) N m


def build(scenario: Scenario) -> RunSetup:
    """The setup of a single scenario (a batch of one)."""
    return build_batch([scenario])


def build_batch(scenarios: Sequence[Scenario]) -> RunSetup:
    """Stack scenarios that share :func:`~pumactl.spec.schema.batch_key` into one vectorised setup.

    Raises
    ------
    ValueError
        If the scenarios do not share a batch key.
    """
    scenarios = tuple(scenarios)
    first = scenarios[0]
    key = schema.batch_key(first)
    if any(schema.batch_key(s) != key for s in scenarios[1:]):
        raise ValueError("scenarios in one batch must share horizon, rates, integrator, "
                         "controller type, trajectory type and noise timing")
    if first.plant.arm is not None:
        plant, model = arm_plants(scenarios)
    else:
        plant_params = [resolve_params(s.plant.uncertainty, s.seed, STREAM_PLANT)
                        for s in scenarios]
        model_params = [resolve_params(s.controller.model, s.seed, STREAM_MODEL, p)
                        for s, p in zip(scenarios, plant_params, strict=True)]
        plant = Puma560(_stack_params(plant_params),
                        viscous=_stack(s.plant.viscous for s in scenarios),
                        coulomb=_stack(s.plant.coulomb for s in scenarios),
                        coulomb_velocity=first.plant.coulomb_velocity)
        model = Puma560(_stack_params(model_params))
    controller = controllers.make([s.controller for s in scenarios], model,
                                  sections=first.extensions)

    t = sample_times(first.sim.duration, first.controller.rate)
    trajs = [trajectories.make(s.trajectory) for s in scenarios]
    reference = _stack_references(trajs, [s.trajectory for s in scenarios], t)
    disturbance = disturbances.make([s.disturbance for s in scenarios], t,
                                    [s.seed for s in scenarios],
                                    np.array([tr.excursion() for tr in trajs]))
    q0 = _stack(tr.initial if s.sim.q0 is None else s.sim.q0
                for s, tr in zip(scenarios, trajs, strict=True))
    qd0 = _stack(s.sim.qd0 for s in scenarios)
    limit = (None if first.plant.torque_limit is None
             else _stack(s.plant.torque_limit for s in scenarios))
    steps = [tr.step for tr in trajs]
    step = None if steps[0] is None else (_stack(st[0] for st in steps),
                                          _stack(st[1] for st in steps),
                                          np.array([st[2] for st in steps]))
    return RunSetup(scenarios, plant, model, controller, reference, step, disturbance,
                    first.sim, q0, qd0, limit)


def arm_plants(scenarios: Sequence[Scenario]) -> tuple:
    """The plant and the controller's model of scenarios whose ``plant.arm`` is set.

    Each run's arm is the arm file's, with the scenario's friction and armature where it
    gives them, then drawn from ``plant.uncertainty`` (a box over the link parameters,
    :mod:`pumactl.plant.chain_uncertainty`, from the run's own stream); its model is the
    arm drawn from ``controller.model`` (``plant``: the true one), without friction, as
    the AKB model is. One arm for the batch when every run has the same, else one per
    run; compiled (numba) unless ``sim.engine`` is numpy.

    Raises
    ------
    PumactlError
        An arm file that does not read, or a draw that is no rigid body.
    """
    from pumactl.plant import arm_files, chain_loop
    from pumactl.plant.chain import ChainBatch, JointFriction
    from pumactl.plant.chain_uncertainty import draw

    first = scenarios[0].plant
    chain = arm_files.load(first.arm, locked=tuple(first.locked))
    # one arm for the batch when no run draws its own and all share the friction
    # (viscous and Coulomb are the per-run keys of an arm's plant)
    same = all(s.plant.uncertainty.mode == "nominal" and s.controller.model.mode == "nominal"
               for s in scenarios) and len({(s.plant.viscous, s.plant.coulomb)
                                            for s in scenarios}) == 1
    plants, models = [], []
    for s in scenarios[:1] if same else scenarios:
        p = s.plant
        f = chain.friction
        given = np.asarray(p.coulomb, dtype=float)
        friction = JointFriction(
            armature=f.armature if p.armature is None else np.asarray(p.armature, dtype=float),
            viscous=np.asarray(p.viscous, dtype=float) if any(p.viscous) else f.viscous,
            coulomb_forward=given if any(p.coulomb) else f.coulomb_forward,
            coulomb_backward=(np.asarray(p.coulomb_backward, dtype=float)
                              if p.coulomb_backward is not None
                              else given if any(p.coulomb) else f.coulomb_backward))
        nominal = Chain(chain.joints, friction, p.coulomb_velocity, name=chain.name,
                        consistency=chain.consistency)
        plant_seed, model_seed = (s.seed if u.seed is None else u.seed
                                  for u in (p.uncertainty, s.controller.model))
        plant = draw(nominal, p.uncertainty, lambda k=plant_seed: rng(k, STREAM_PLANT),
                     f"the draw of seed {plant_seed}")
        model = draw(_without_friction(nominal), s.controller.model,
                     lambda k=model_seed: rng(k, STREAM_MODEL),
                     f"controller.model's draw of seed {model_seed}",
                     plant=_without_friction(plant))
        plants.append(plant)
        models.append(model)
    if scenarios[0].sim.engine != "numpy" and chain_loop.available():
        # the same dynamics, compiled: the loop's RK4 and the laws' model terms
        return (chain_loop.CompiledChain(plants), chain_loop.CompiledChain(
            models, friction=False))
    if same:
        return plants[0], models[0]
    return ChainBatch(plants), ChainBatch(models)


def _without_friction(chain: Chain) -> Chain:
    """The same arm with its armature and no friction: what a controller's model is."""
    from pumactl.plant.chain import JointFriction

    zero = np.zeros(chain.n)
    return Chain(chain.joints, JointFriction(chain.friction.armature, zero, zero, zero),
                 chain.coulomb_velocity, name=chain.name, consistency=chain.consistency)


def _stack(rows) -> np.ndarray:
    return np.array([np.asarray(r, dtype=float) for r in rows])


def _stack_params(params: list[Puma560Params]) -> Puma560Params:
    if len(params) == 1:
        return params[0]  # a single plant keeps the faster unbatched model
    return Puma560Params(np.stack([p.values for p in params]))


def _stack_references(trajs, specs, t) -> Reference:
    """One (T, 3) reference when every member follows the same trajectory, else (T, N, 3)."""
    if all(spec == specs[0] for spec in specs):
        return trajs[0].sample(t)
    refs = [tr.sample(t) for tr in trajs]
    return Reference(*(np.stack([r[i] for r in refs], axis=1) for i in range(3)))


@dataclass(frozen=True)
class RunOutcome:
    """A finished batch: its setup, signals, metrics and simulation wall time (s)."""

    setup: RunSetup
    result: SimResult
    metrics: Metrics
    sim_wall_time: float

    @property
    def scenario(self) -> Scenario:
        """The first (for a single run: the only) scenario."""
        return self.setup.scenarios[0]


def run_batch(scenarios: Sequence[Scenario], *, threads: int = 0,
              keep_series: bool = True,
              before: Callable[[RunSetup], None] | None = None) -> RunOutcome:
    """Simulate scenarios that share a batch key in one vectorised loop, and measure them.

    ``threads`` bounds the compiled kernel's threads (0: one per core); a worker
    of a process pool passes 1, so that the pool does not oversubscribe the cores.
    ``keep_series=False`` keeps no time series: the compiled loop then streams the
    metrics and allocates no per-period array (``outcome.result.has_series`` is False).
    ``before(setup)`` is called once the batch is built, before it runs: it may
    prepare the controller (``hdl-ranges`` starts recording the datapath's extremes),
    and reads it back from ``outcome.setup`` afterwards.
    """
    setup = build_batch(scenarios)
    if before is not None:
        before(setup)
    spec = setup.scenarios[0].metrics
    mp = metric_setup(sample_times(setup.settings.duration, setup.controller.rate), spec,
                      setup.step, len(setup.scenarios), setup.q0.shape[1])
    start = time.perf_counter()
    result = simulate(setup.plant, setup.controller, setup.reference, setup.disturbance,
                      setup.settings, setup.q0, setup.qd0, setup.torque_limit,
                      threads=threads, keep_series=keep_series, metrics=mp)
    wall = time.perf_counter() - start
    metrics = compute(result, spec, setup.step)
    return RunOutcome(setup, result, metrics, wall)


def run_scenario(scenario: Scenario) -> RunOutcome:
    """Simulate one scenario and compute its metrics."""
    return run_batch([scenario])
