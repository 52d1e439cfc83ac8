"""The optimisers of ``pumactl tune``, behind one loop: a generation in, its scores out.

Each optimiser works in the unit box [0, 1]^d (:class:`pumactl.batch.search.Space`
maps it to the scenario's units) and hands each generation to ``evaluate`` as one
(P, d) array, which the tuner simulates as one batch. ``evaluate`` returns what to
minimise (P, m) and each candidate's constraint violation (P,), 0 when feasible.

- ``cmaes``: CMA-ES from the ``cma`` package (N. Hansen), with its bound handling.
- ``de``: SciPy's differential evolution, one generation per vectorised call.
- ``nsga2``: NSGA-II from ``pymoo``, constraint-dominated (feasible first), for
  several objectives.

Every optimiser's draws come from its own seeded stream, so the same spec proposes
the same candidates: ``--resume`` replays the finished generations from the
checkpoint and the search continues bit for bit.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import numpy as np

from pumactl.spec.tune import OptimizerSpec

Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def run(method: str, spec: OptimizerSpec, x0: np.ndarray, n_objectives: int,
        evaluate: Evaluate) -> None:
    """Run ``method`` (cmaes, de or nsga2) with the settings of ``spec`` from ``x0`` (d,)
    in the unit box; every generation goes through ``evaluate``. Stops after
    ``spec.budget`` generations (sooner if CMA-ES meets one of its own stopping rules,
    such as a collapsed step size)."""
    {"cmaes": _cmaes, "de": _de, "nsga2": _nsga2}[method](spec, np.asarray(x0, float),
                                                         n_objectives, evaluate)


def initial_population(size: int, x0: np.ndarray, seed: int) -> np.ndarray:
    """``x0`` and ``size - 1`` Latin-hypercube points of the unit box (size, d): the first
    generation of DE and NSGA-II, so both start from the base scenario's gains too."""
    rng = np.random.default_rng([seed, 0x4C4853])  # its own stream, apart from the search's
    n, d = size - 1, len(x0)
    strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    points = (strata + rng.uniform(size=(n, d))) / n
    return np.vstack([x0[None, :], points])


@contextlib.contextmanager
def _own_global_stream(state: list) -> Iterator[None]:
    """Run a block on ``numpy.random``'s global stream as ``state[0]`` left it, and keep
    what the block leaves: ``cma`` draws from the global stream, and nothing else that
    runs between two generations may move it (or the search would not replay)."""
    outside = np.random.get_state()  # noqa: NPY002 - cma uses the legacy global stream
    if state[0] is not None:
        np.random.set_state(state[0])  # noqa: NPY002
    try:
        yield
    finally:
        state[0] = np.random.get_state()  # noqa: NPY002
        np.random.set_state(outside)  # noqa: NPY002


def _cmaes(spec: OptimizerSpec, x0, n_objectives, evaluate: Evaluate) -> None:
    import cma

    # cma takes 0 (and None) as "seed from the clock": shift, never 0.
    options = {"bounds": [0.0, 1.0], "popsize": spec.population, "seed": spec.seed + 1,
               "verbose": -10, "verb_log": 0, "verb_disp": 0, "verb_filenameprefix": "",
               "maxiter": spec.budget}
    state: list = [None]
    with _own_global_stream(state):
        es = cma.CMAEvolutionStrategy(list(np.clip(x0, 0.0, 1.0)), spec.sigma0, options)
    for generation in range(spec.budget):
        if generation and es.stop():
            break
        with _own_global_stream(state):
            X = np.array(es.ask())
        values, _ = evaluate(X)
        with _own_global_stream(state):
            es.tell(list(X), [float(v) for v in values[:, 0]])


def _de(spec: OptimizerSpec, x0, n_objectives, evaluate: Evaluate) -> None:
    from scipy.optimize import differential_evolution

    d = len(x0)

    def batch(x: np.ndarray) -> np.ndarray:  # SciPy passes (d, P) when vectorized
        values, _ = evaluate(np.ascontiguousarray(x.T))
        return values[:, 0]

    differential_evolution(
        batch, [(0.0, 1.0)] * d, maxiter=spec.budget - 1,
        init=initial_population(spec.population, np.clip(x0, 0.0, 1.0), spec.seed),
        rng=np.random.default_rng(spec.seed), polish=False, tol=0.0, atol=0.0,
        updating="deferred", vectorized=True)


def _nsga2(spec: OptimizerSpec, x0, n_objectives, evaluate: Evaluate) -> None:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    d = len(x0)
    problem = Problem(n_var=d, n_obj=n_objectives, n_ieq_constr=1, xl=np.zeros(d),
                      xu=np.ones(d))
    algorithm = NSGA2(pop_size=spec.population, sampling=initial_population(
        spec.population, np.clip(x0, 0.0, 1.0), spec.seed))
    algorithm.setup(problem, termination=("n_gen", spec.budget), seed=spec.seed,
                    verbose=False)
    while algorithm.has_next():
        population = algorithm.ask()
        values, violation = evaluate(np.array(population.get("X")))
        # pymoo: G <= 0 is feasible, and infeasible candidates rank by G.
        Evaluator().eval(StaticProblem(problem, F=values, G=violation[:, None]), population)
        algorithm.tell(infills=population)
