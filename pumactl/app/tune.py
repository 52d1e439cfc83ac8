"""``pumactl tune``: an evolutionary search over a scenario's gains, robust over Monte Carlo
samples, checkpointed per generation, checked on held-out samples.

This composes the layers: the plan and its batches (:mod:`pumactl.batch.search`), the
optimisers (:mod:`pumactl.batch.optimizers`), the scores (:mod:`pumactl.analysis.objective`)
and the files (:mod:`pumactl.io`). The folder it writes:

- ``tune.resolved.yaml``: the spec, with the plan's hash on its first line (what
  ``--resume`` checks);
- ``checkpoint.jsonl``: every finished generation, its candidates and scores, exact;
- ``history.csv``: every evaluation (parameters, aggregated metrics, objective);
- ``best.yaml``: the best candidate as a scenario that ``pumactl run`` takes;
- ``convergence.png``; for several objectives ``pareto.csv`` and ``pareto.png``;
- ``held_out.csv`` and ``TUNE.md``: the held-out check against the baseline.

**Resume.** The optimisers draw from their own seeded streams, so a search proposes
the same candidates whenever it runs. ``--resume`` runs the optimiser again from the
start and answers each finished generation from the checkpoint (refusing one whose
candidates differ), then simulates the rest: the same ``history.csv``, bit for bit,
as a search that was never interrupted.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from pumactl.analysis import objective as obj
from pumactl.app.tune_outcome import TuneOutcome
from pumactl.app.tune_report import report, show_value
from pumactl.batch import optimizers, search
from pumactl.batch.executors import Session
from pumactl.io import files, jobs
from pumactl.io.tune_files import (
    CHECKPOINT,
    Generation,
    evaluations,
    read_checkpoint,
    write_checkpoint,
    write_front,
    write_held_out,
    write_history,
)
from pumactl.spec import PumactlError, resolved_dict
from pumactl.spec.schema import to_plain

__all__ = ["TuneOutcome", "default_folder", "load", "run_tune"]

load = search.load
RESOLVED = "tune.resolved.yaml"
KIND = jobs.Kind(name="tune", results="tune", work="search", resolved=RESOLVED,
                 changed="its spec, base scenario or samples", made=("history.csv",))


def default_folder(root: Path, plan: search.TunePlan) -> Path:
    """``root/tune/<UTC time>-<safe name>``, never an existing folder."""
    return KIND.default_folder(root, plan.spec.name)


class _Search:
    """The optimiser's ``evaluate``: replay from the checkpoint, else simulate and save."""

    def __init__(self, plan: search.TunePlan, folder: Path, done: list[Generation],
                 session: Session, on_generation: Callable[[int, int, float], None]) -> None:
        self.plan, self.folder, self.session = plan, folder, session
        self.done = done
        self.generations: list[Generation] = []
        self.on_generation = on_generation
        self.runs = 0

    def __call__(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = len(self.generations)
        if g < len(self.done):
            old = self.done[g]
            if old.u.shape != u.shape or not np.array_equal(old.u, u):
                raise PumactlError(f"{self.folder}: generation {g} of the checkpoint does not "
                                   "match what this search proposes (a different optimiser or "
                                   "package version?); resume with the setup that ran it, or "
                                   "use a new --out")
            samples = len(self.plan.samples)
            objectives = len(self.plan.spec.objective.names) \
                if self.plan.spec.objective.multi else 1
            for score in old.scores:
                if score.diverged > samples or len(score.objectives) != objectives:
                    raise PumactlError(
                        f"{self.folder}: generation {g} of the checkpoint claims "
                        f"{score.diverged} diverged of {samples} samples and "
                        f"{len(score.objectives)} objectives where this search has "
                        f"{objectives}; the checkpoint is damaged")
            generation = old
        else:
            generation = self._simulate(g, u)
        self.generations.append(generation)
        best = _best_value(self.generations)
        self.on_generation(g, len(self.done), best)
        violation = np.array([s.violation for s in generation.scores])
        return generation.told, violation

    def _simulate(self, g: int, u: np.ndarray) -> Generation:
        plan, spec = self.plan, self.plan.spec
        candidates = [plan.space.values(x) for x in u]
        runs = plan.runs(candidates, plan.samples, label=f"generation {g} candidate ")
        records = search.evaluate(plan, runs, self.session)
        self.runs += len(runs)
        s = len(plan.samples)
        scores = [obj.score(records[c * s:(c + 1) * s], spec.objective.terms,
                            spec.objective.aggregate, spec.objective.joints, spec.constraints)
                  for c in range(len(candidates))]
        generation = Generation(g, u, scores)
        self._save(generation)
        return generation

    def _save(self, generation: Generation) -> None:
        finished = [*self.generations, generation]
        write_checkpoint(self.folder, finished)
        write_history(self.folder / "history.csv", self.plan, finished)


def _best_value(generations: list[Generation]) -> float:
    values = [s.objectives[0] for g in generations for s in g.scores if s.feasible]
    return float(min(values)) if values else math.nan


def prepare(plan: search.TunePlan, folder: Path, *, resume: bool
            ) -> tuple[jobs.Job, list[Generation]]:
    """Create (or reopen, with ``resume``) the tune folder; return the finished generations.

    Raises
    ------
    PumactlError
        A folder with content without ``resume``; with it, a missing folder, one that
        holds another search (its spec, base scenario or samples changed), or a
        damaged checkpoint.
    """
    job = jobs.open_job(folder, KIND, plan.digest,
                        yaml.safe_dump(to_plain(plan.spec), sort_keys=False), resume=resume)
    try:
        return job, (read_checkpoint(folder) if resume else [])
    except BaseException:
        job.release()
        raise


def run_tune(plan: search.TunePlan, folder: Path, *, resume: bool = False,
             executor: str = "serial", workers: int | None = None,
             scheduler: str | None = None, plots: bool = True,
             on_generation: Callable[[int, int, float], None] = lambda g, done, best: None,
             ) -> TuneOutcome:
    """Search, then check the best candidate on the held-out samples; write the folder.

    ``executor`` is ``serial`` by default: the compiled kernel then runs each
    generation's batch on every core of this process, with no pool to start. A new
    search that fails or is interrupted before its first generation leaves no
    folder behind; one with finished generations keeps them for ``--resume``.
    """
    start = time.perf_counter()
    job, done = prepare(plan, folder, resume=resume)
    try:
        return _search_and_write(plan, folder, job, done, start, executor=executor,
                                 workers=workers, scheduler=scheduler, plots=plots,
                                 on_generation=on_generation)
    finally:
        job.release()


def _search_and_write(plan: search.TunePlan, folder: Path, job: jobs.Job,
                      done: list[Generation], start: float, *, executor: str,
                      workers: int | None, scheduler: str | None, plots: bool,
                      on_generation: Callable[[int, int, float], None]) -> TuneOutcome:
    spec = plan.spec
    n_objectives = len(spec.objective.names) if spec.objective.multi else 1
    try:
        with Session(executor, workers, scheduler) as session:
            searcher = _Search(plan, folder, done, session, on_generation)
            optimizers.run(spec.method, spec.optimizer, plan.start, n_objectives, searcher)
            generations = searcher.generations
            if len(generations) < len(done):
                raise PumactlError(f"{folder}: the checkpoint holds more generations than "
                                   "this search makes; resume with the spec that ran it")
            best_u, best_score = obj.best_of([(u, s) for _, u, s in evaluations(generations)],
                                             spec.objective.multi)
            best = plan.space.values(best_u) if best_u is not None else {}
            held = (check_held_out(plan, best, session) if best_u is not None else None)
    except BaseException:
        if not (folder / CHECKPOINT).exists():
            job.abandon()
        raise
    write_history(folder / "history.csv", plan, generations)
    outcome = TuneOutcome(folder, len(generations), sum(len(g.scores) for g in generations),
                          searcher.runs, min(len(done), len(generations)), best, best_score,
                          held, 0.0, scores=[sc for _, _, sc in evaluations(generations)])
    outcome.files.append(folder / "history.csv")
    if best_u is not None:
        outcome.files.append(write_best(plan, best, best_score, folder / "best.yaml"))
    if held is not None:
        outcome.files.append(write_held_out(folder / "held_out.csv", plan, held))
    if spec.objective.multi:
        values, front = _front(generations)
        outcome.front = int(front.sum())
        outcome.files.append(write_front(folder / "pareto.csv", plan, generations, values,
                                         front))
    if plots:
        from pumactl.io import tune_figures  # matplotlib is slow to import

        outcome.files.append(tune_figures.convergence(
            [(g, s) for g, _, s in evaluations(generations)], folder / "convergence.png",
            spec.objective.multi))
        if spec.objective.multi:
            outcome.files.append(tune_figures.pareto(values, front, list(spec.objective.names),
                                                     folder / "pareto.png"))
    outcome.seconds = time.perf_counter() - start
    files.write_text(folder / "TUNE.md", report(plan, outcome))
    outcome.files.append(folder / "TUNE.md")
    return outcome


def _front(generations: list[Generation]) -> tuple[np.ndarray, np.ndarray]:
    values = np.array([s.objectives for _, _, s in evaluations(generations)])
    return values, obj.non_dominated(values)


def check_held_out(plan: search.TunePlan, best: dict, session: Session) -> obj.HeldOut:
    """The tuned and the baseline gains on the held-out draws, compared pair by pair."""
    spec = plan.spec
    tuned_runs = plan.runs([best], plan.held_out, label="held-out tuned ")
    base_runs = plan.runs([{}], plan.held_out, label="held-out baseline ",
                          extra=spec.held_out.baseline)
    records = search.evaluate(plan, [*tuned_runs, *base_runs], session)
    h = len(plan.held_out)
    o = spec.objective
    return obj.held_out(records[:h], records[h:], o.terms, o.aggregate, o.joints,
                        spec.constraints)


def write_best(plan: search.TunePlan, best: dict, score: obj.Score, path: Path) -> Path:
    """The best candidate as a whole scenario (the base, nominal plant and the base's own
    seed, with the tuned values), every default filled in."""
    scenario = plan.scenario(best, {}, f"{plan.source} (best)")
    data = resolved_dict(scenario)
    data["name"] = f"{plan.spec.name}-best"
    values = ", ".join(f"{k} = {show_value(v, 6)}" for k, v in best.items())
    objective = (", ".join(f"{n} {x:.6g}" for n, x in zip(plan.spec.objective.names,
                                                          score.objectives, strict=True))
                 if plan.spec.objective.multi else f"{score.objectives[0]:.6g}")
    header = (f"# Tuned by pumactl tune {plan.source}: {values}\n"
              f"# search objective {objective} over {len(plan.samples)} samples; the held-out "
              "check is in TUNE.md\n")
    files.write_text(path, header + yaml.safe_dump(data, sort_keys=False))
    return path
