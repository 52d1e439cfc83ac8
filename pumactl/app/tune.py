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

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from pumactl.analysis import objective as obj
from pumactl.app.tune_report import report, show_value
from pumactl.batch import optimizers, search
from pumactl.batch.executors import Session
from pumactl.io import files
from pumactl.io.tables import write_csv
from pumactl.spec import PumactlError, resolved_dict
from pumactl.spec.schema import to_plain

__all__ = ["TuneOutcome", "default_folder", "load", "run_tune"]

load = search.load
RESOLVED = "tune.resolved.yaml"
CHECKPOINT = "checkpoint.jsonl"


def default_folder(root: Path, plan: search.TunePlan) -> Path:
    """``root/tune/<UTC time>-<safe name>``, never an existing folder."""
    return files.default_folder(root, "tune", plan.spec.name)


@dataclass
class Generation:
    """One finished generation: its unit-box candidates (P, d) and each one's score."""

    index: int
    u: np.ndarray
    scores: list[obj.Score]

    @property
    def told(self) -> np.ndarray:
        """What the optimiser is told (P, m): the objectives, or the penalty."""
        return np.array([s.optimiser_values() for s in self.scores])

    def to_json(self) -> str:
        return json.dumps({
            "generation": self.index, "u": self.u.tolist(),
            "scores": [{"objectives": s.objectives.tolist(), "terms": s.terms,
                        "violation": s.violation, "diverged": s.diverged}
                       for s in self.scores]})

    @staticmethod
    def from_json(line: str) -> Generation:
        d = json.loads(line)
        scores = [obj.Score(np.array(s["objectives"], dtype=float), s["terms"],
                            s["violation"], s["diverged"]) for s in d["scores"]]
        return Generation(d["generation"], np.array(d["u"], dtype=float), scores)


@dataclass(frozen=True)
class HeldOut:
    """The held-out check: per-sample scores of the tuned and the baseline gains."""

    tuned: np.ndarray        # (H,) or (H, m) per sample; NaN where diverged
    baseline: np.ndarray
    tuned_score: obj.Score   # aggregated as the search aggregates
    baseline_score: obj.Score
    pairs: dict[str, obj.Paired]  # the objective (or each objective), then each term


@dataclass
class TuneOutcome:
    folder: Path
    generations: int
    evaluations: int
    runs: int
    resumed: int                      # generations answered from the checkpoint
    best: dict                        # the best candidate's scenario overrides
    best_score: obj.Score | None
    held_out: HeldOut | None
    seconds: float
    front: int | None = None          # several objectives: non-dominated evaluations
    files: list[Path] = field(default_factory=list)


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
        lines = [g.to_json() for g in self.generations] + [generation.to_json()]
        files.write_text(self.folder / CHECKPOINT, "\n".join(lines) + "\n")
        write_history(self.folder / "history.csv", self.plan,
                      [*self.generations, generation])


def _best_value(generations: list[Generation]) -> float:
    values = [s.objectives[0] for g in generations for s in g.scores if s.feasible]
    return float(min(values)) if values else math.nan


def history_rows(plan: search.TunePlan, generations: list[Generation]
                 ) -> tuple[list[str], list[list]]:
    """``history.csv``: one row per evaluation, in the order the search made them."""
    spec = plan.spec
    names = list(spec.objective.names)
    extra = [c for c in spec.constraints if c not in names]
    objective_cols = ([f"objective_{n}" for n in names] if spec.objective.multi
                      else ["objective"])
    header = ["evaluation", "generation", "candidate", *plan.space.columns, "feasible",
              "violation", "diverged", *objective_cols, *names, *extra]
    rows, k = [], 0
    for g in generations:
        for c, (u, s) in enumerate(zip(g.u, g.scores, strict=True)):
            rows.append([k, g.index, c, *plan.space.decode(u), s.feasible, s.violation, s.diverged,
                         *s.objectives, *(s.terms[n] for n in names),
                         *(s.terms[n] for n in extra)])
            k += 1
    return header, [[_cell(v) for v in row] for row in rows]


def write_history(path: Path, plan: search.TunePlan, generations: list[Generation]) -> None:
    header, rows = history_rows(plan, generations)
    write_csv(path, header, rows)


def _cell(x) -> str:
    if isinstance(x, bool | np.bool_):
        return "true" if x else "false"
    if isinstance(x, float | np.floating):
        return "" if math.isnan(x) else format(float(x), ".12g")
    return str(x)


def prepare(plan: search.TunePlan, folder: Path, *, resume: bool) -> list[Generation]:
    """Create (or reopen, with ``resume``) the tune folder; return the finished generations.

    Raises
    ------
    PumactlError
        A folder with content without ``resume``; with it, a missing folder, or one
        that holds another search (its spec, base scenario or samples changed).
    """
    if not resume:
        files.claim_folder(folder, hint="use --resume to continue that search, or another "
                                        "--out")
        try:
            folder.mkdir(parents=True, exist_ok=True)
            files.write_plan(folder / RESOLVED, plan.digest,
                             yaml.safe_dump(to_plain(plan.spec), sort_keys=False))
        except OSError as err:
            raise PumactlError(f"{folder}: cannot create the tune folder: {err.strerror}"
                               ) from None
        return []
    files.check_resumable(folder, RESOLVED, plan.digest, what="search", kind="tune",
                          changed="its spec, base scenario or samples")
    done = []
    path = folder / CHECKPOINT
    if path.exists():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            try:
                done.append(Generation.from_json(line))
            except (ValueError, KeyError, TypeError):
                raise PumactlError(f"{path}: line {n} is not a finished generation; the "
                                   "checkpoint is damaged") from None
    return done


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
    existed = folder.exists()
    done = prepare(plan, folder, resume=resume)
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
            best_u, best_score = choose_best(plan, generations)
            best = plan.space.values(best_u) if best_u is not None else {}
            held = (check_held_out(plan, best, session) if best_u is not None else None)
    except BaseException:
        if not resume and not (folder / CHECKPOINT).exists():
            _remove_empty(folder, keep_root=existed)
        raise
    write_history(folder / "history.csv", plan, generations)
    outcome = TuneOutcome(folder, len(generations), sum(len(g.scores) for g in generations),
                          searcher.runs, min(len(done), len(generations)), best, best_score,
                          held, 0.0)
    outcome.files.append(folder / "history.csv")
    if best_u is not None:
        outcome.files.append(write_best(plan, best, best_score, folder / "best.yaml"))
    if held is not None:
        outcome.files.append(write_held_out(plan, held, folder / "held_out.csv"))
    if spec.objective.multi:
        values, front = _front(generations)
        outcome.front = int(front.sum())
        outcome.files.append(write_front(plan, generations, values, front,
                                         folder / "pareto.csv"))
    if plots:
        from pumactl.io import tune_figures  # matplotlib is slow to import

        outcome.files.append(tune_figures.convergence(
            _evaluations(generations), folder / "convergence.png", spec.objective.multi))
        if spec.objective.multi:
            outcome.files.append(tune_figures.pareto(values, front, list(spec.objective.names),
                                                     folder / "pareto.png"))
    outcome.seconds = time.perf_counter() - start
    files.write_text(folder / "TUNE.md", report(plan, outcome))
    outcome.files.append(folder / "TUNE.md")
    return outcome


def _remove_empty(folder: Path, *, keep_root: bool) -> None:
    """Remove what :func:`prepare` made in a new folder that holds no finished generation."""
    files.remove_unfinished(folder, (RESOLVED, "history.csv"), keep_root=keep_root)


def _evaluations(generations: list[Generation]) -> list[tuple[int, obj.Score]]:
    return [(g.index, s) for g in generations for s in g.scores]


def _front(generations: list[Generation]) -> tuple[np.ndarray, np.ndarray]:
    values = np.array([s.objectives for _, s in _evaluations(generations)])
    return values, obj.non_dominated(values)


def choose_best(plan: search.TunePlan, generations: list[Generation]
                ) -> tuple[np.ndarray | None, obj.Score | None]:
    """The feasible evaluation with the smallest objective (the first, on a tie). For
    several objectives: the point of the front nearest the ideal point, each objective
    scaled to [0, 1] over the front (a compromise; ``pareto.csv`` lists the rest)."""
    points = [(u, s) for g in generations for u, s in zip(g.u, g.scores, strict=True)]
    feasible = [(u, s) for u, s in points if s.feasible]
    if not feasible:
        return None, None
    if not plan.spec.objective.multi:
        k = int(np.argmin([s.objectives[0] for _, s in feasible]))
        return feasible[k]
    values = np.array([s.objectives for _, s in feasible])
    front = np.flatnonzero(obj.non_dominated(values))
    v = values[front]
    span = np.where(v.max(0) > v.min(0), v.max(0) - v.min(0), 1.0)
    k = front[int(np.argmin(np.linalg.norm((v - v.min(0)) / span, axis=1)))]
    return feasible[k]


def check_held_out(plan: search.TunePlan, best: dict, session: Session) -> HeldOut:
    """The tuned and the baseline gains on the held-out samples, paired per sample."""
    spec = plan.spec
    baseline = spec.held_out.baseline
    tuned_runs = plan.runs([best], plan.held_out, label="held-out tuned ")
    base_runs = plan.runs([{}], plan.held_out, label="held-out baseline ", extra=baseline)
    records = search.evaluate(plan, [*tuned_runs, *base_runs], session)
    h = len(plan.held_out)
    tuned, base = records[:h], records[h:]
    o = spec.objective
    a, b = obj.per_sample(tuned, o.terms, o.joints), obj.per_sample(base, o.terms, o.joints)
    pairs = {}
    if o.multi:
        for k, name in enumerate(o.names):
            pairs[f"objective {name}"] = obj.paired(a[:, k], b[:, k])
    else:
        pairs["objective"] = obj.paired(a, b)
    for name in o.names if not o.multi else ():  # (several: each term is an objective row)
        pairs[name] = obj.paired(obj.per_run(tuned, lambda f, n=name: obj.term(f, n, o.joints)),
                                 obj.per_run(base, lambda f, n=name: obj.term(f, n, o.joints)))
    for name in spec.constraints:  # read as the bound reads it: the largest |value|
        if name not in o.names:
            pairs[name] = obj.paired(
                obj.per_run(tuned, lambda f, n=name: obj.largest_magnitude(f, n)),
                obj.per_run(base, lambda f, n=name: obj.largest_magnitude(f, n)))
    score = lambda recs: obj.score(recs, o.terms, o.aggregate, o.joints, spec.constraints)  # noqa: E731
    return HeldOut(a, b, score(tuned), score(base), pairs)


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


def write_held_out(plan: search.TunePlan, held: HeldOut, path: Path) -> Path:
    o = plan.spec.objective
    names = list(o.names) if o.multi else ["objective"]
    a = held.tuned.reshape(len(held.tuned), -1)
    b = held.baseline.reshape(len(held.baseline), -1)
    header = ["sample"] + [f"tuned_{n}" for n in names] + [f"baseline_{n}" for n in names]
    rows = [[i, *(_cell(float(x)) for x in a[i]), *(_cell(float(x)) for x in b[i])]
            for i in range(len(a))]
    write_csv(path, header, rows)
    return path


def write_front(plan: search.TunePlan, generations: list[Generation], values: np.ndarray,
                front: np.ndarray, path: Path) -> Path:
    """``pareto.csv``: the non-dominated feasible evaluations (``front``, a mask over every
    evaluation's ``values``), by the first objective."""
    points = [(g.index, c, u) for g in generations for c, u in enumerate(g.u)]
    names = list(plan.spec.objective.names)
    rows = []
    for k in sorted(np.flatnonzero(front), key=lambda k: values[k][0]):
        g, c, u = points[k]
        rows.append([g, c, *(_cell(x) for x in plan.space.decode(u)),
                     *(_cell(float(x)) for x in values[k])])
    write_csv(path, ["generation", "candidate", *plan.space.columns, *names], rows)
    return path

