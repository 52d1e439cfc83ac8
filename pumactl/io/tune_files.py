"""The files of a tune folder: the checkpoint (its format, exact), and the CSV tables.

- ``checkpoint.jsonl``: one line per finished generation, its unit-box candidates
  and each one's score, and a SHA-256 of both; JSON floats round-trip exactly, so
  ``--resume`` replays a generation bit for bit, and a line whose checksum does not
  match (edited, or torn) is refused before it is trusted;
- ``history.csv``: every evaluation (parameters, feasibility, aggregated metrics,
  objective) in the order the search made them;
- ``held_out.csv``: the held-out check's per-draw objectives;
- ``pareto.csv``: the non-dominated feasible evaluations of a search of several
  objectives.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pumactl.analysis.objective import HeldOut, Score
from pumactl.io.files import read_regular_text, write_text
from pumactl.io.tables import write_csv
from pumactl.spec import PumactlError

if TYPE_CHECKING:  # the type only: the search plan is built in pumactl.batch
    from pumactl.batch.search import TunePlan

CHECKPOINT = "checkpoint.jsonl"


@dataclass
class Generation:
    """One finished generation: its unit-box candidates ``u`` (P, d) and each one's score."""

    index: int
    u: np.ndarray
    scores: list[Score]

    @property
    def told(self) -> np.ndarray:
        """What the optimiser is told (P, m): the objectives, or the penalty."""
        return np.array([s.optimiser_values() for s in self.scores])

    def _content(self) -> dict:
        return {"generation": self.index, "u": self.u.tolist(),
                "scores": [{"objectives": s.objectives.tolist(), "terms": s.terms,
                            "violation": s.violation, "diverged": s.diverged}
                           for s in self.scores]}

    def to_json(self) -> str:
        content = self._content()
        return json.dumps({**content, "sha256": _checksum(content)})

    @staticmethod
    def from_json(line: str) -> Generation:
        """The generation of one checkpoint line.

        Raises ValueError when the line's checksum is missing or does not match its
        content, or its scores do not pair with its candidates."""
        d = json.loads(line)
        if not isinstance(d, dict):
            raise ValueError("it is not a JSON object")
        stated = d.pop("sha256", None)
        if stated is None:
            raise ValueError("it has no checksum")
        if stated != _checksum(d):
            raise ValueError("its checksum does not match its candidates and scores")
        # a checksum recomputed after an edit passes the line above: every field is
        # checked for what it says, so nothing a search could not have written is kept
        index = d.get("generation")
        if not (type(index) is int and index >= 0):
            raise ValueError(f"generation {index!r} is not a count")
        rows = d.get("u")
        if not (isinstance(rows, list) and rows and all(
                isinstance(r, list) and r and len(r) == len(rows[0])
                and all(_number(x) and 0.0 <= x <= 1.0 for x in r) for r in rows)):
            raise ValueError("its candidates are not rows of numbers in the unit box")
        raw = d.get("scores")
        if not (isinstance(raw, list) and len(raw) == len(rows)):
            raise ValueError(f"it has {len(raw) if isinstance(raw, list) else 'no'} scores "
                             f"for {len(rows)} candidates")
        scores = [_score(s) for s in raw]
        if len({len(s.objectives) for s in scores}) != 1:
            raise ValueError("its scores have different numbers of objectives")
        return Generation(index, np.array(rows, dtype=float), scores)


def _number(x, *, nan: bool = False) -> bool:
    """A JSON number (not a bool), finite unless ``nan`` admits NaN."""
    return (isinstance(x, int | float) and not isinstance(x, bool)
            and (math.isfinite(x) or (nan and math.isnan(x))))


def _score(s) -> Score:
    """One candidate's score of a checkpoint line, every field checked.

    Raises ValueError naming the field that no search could have written."""
    if not isinstance(s, dict):
        raise ValueError("a score is not a JSON object")
    violation, diverged = s.get("violation"), s.get("diverged")
    if not (_number(violation) and violation >= 0):
        raise ValueError(f"violation {violation!r} is not a finite number >= 0")
    if not (type(diverged) is int and diverged >= 0):
        raise ValueError(f"diverged {diverged!r} is not a count of samples")
    objectives = s.get("objectives")
    # an infeasible candidate's objectives may be undefined (NaN), a feasible one's not
    if not (isinstance(objectives, list) and objectives and
            all(_number(x, nan=violation > 0) for x in objectives)):
        raise ValueError(f"objectives {objectives!r} are not finite numbers")
    terms = s.get("terms")
    if not (isinstance(terms, dict) and all(isinstance(k, str) and _number(v, nan=True)
                                            for k, v in terms.items())):
        raise ValueError("its terms are not named numbers")
    if diverged and violation == 0:
        raise ValueError(f"{diverged} diverged samples in a feasible score")
    return Score(np.array(objectives, dtype=float), terms, float(violation), diverged)


def _checksum(content: dict) -> str:
    """SHA-256 of a generation's content in a canonical JSON form."""
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def write_checkpoint(folder: Path, generations: list[Generation]) -> None:
    """Rewrite ``checkpoint.jsonl`` with every finished generation, atomically."""
    write_text(folder / CHECKPOINT, "".join(g.to_json() + "\n" for g in generations))


def read_checkpoint(folder: Path) -> list[Generation]:
    """The finished generations of ``folder/checkpoint.jsonl`` (none if it is absent).

    Raises
    ------
    PumactlError
        A line that is not a finished generation (the checkpoint is damaged).
    """
    path = folder / CHECKPOINT
    if not path.exists():
        return []
    done = []
    try:
        text = read_regular_text(path)
    except UnicodeDecodeError:
        raise PumactlError(f"{path}: is not UTF-8 text; the checkpoint is damaged") from None
    for n, line in enumerate(text.splitlines(), start=1):
        try:
            generation = Generation.from_json(line)
            if generation.index != n - 1:
                raise ValueError(f"it says generation {generation.index}, where line {n} "
                                 f"holds generation {n - 1}")
            if done and generation.u.shape[1] != done[0].u.shape[1]:
                raise ValueError(f"its candidates have {generation.u.shape[1]} parameters, "
                                 f"the first generation's {done[0].u.shape[1]}")
            done.append(generation)
        except (ValueError, KeyError, TypeError, AttributeError, RecursionError) as err:
            why = f" ({err})" if isinstance(err, ValueError) and \
                not isinstance(err, json.JSONDecodeError) else ""
            raise PumactlError(f"{path}: line {n} is not a finished generation{why}; the "
                               "checkpoint is damaged") from None
    return done


def evaluations(generations: list[Generation]) -> list[tuple[int, np.ndarray, Score]]:
    """Every evaluation, in search order: ``(generation, candidate u, score)``."""
    return [(g.index, u, s) for g in generations
            for u, s in zip(g.u, g.scores, strict=True)]


def cell(x) -> str:
    """A CSV cell: ``true``/``false``, 12 significant digits, empty for NaN."""
    if isinstance(x, bool | np.bool_):
        return "true" if x else "false"
    if isinstance(x, float | np.floating):
        return "" if math.isnan(x) else format(float(x), ".12g")
    return str(x)


def write_history(path: Path, plan: TunePlan, generations: list[Generation]) -> None:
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
    write_csv(path, header, [[cell(v) for v in row] for row in rows])


def write_held_out(path: Path, plan: TunePlan, held: HeldOut) -> Path:
    """``held_out.csv``: each held-out draw's objective(s), tuned and baseline."""
    o = plan.spec.objective
    names = list(o.names) if o.multi else ["objective"]
    a = held.tuned.reshape(len(held.tuned), -1)
    b = held.baseline.reshape(len(held.baseline), -1)
    header = ["sample"] + [f"tuned_{n}" for n in names] + [f"baseline_{n}" for n in names]
    rows = [[i, *(cell(float(x)) for x in a[i]), *(cell(float(x)) for x in b[i])]
            for i in range(len(a))]
    write_csv(path, header, rows)
    return path


def write_front(path: Path, plan: TunePlan, generations: list[Generation], values: np.ndarray,
                front: np.ndarray) -> Path:
    """``pareto.csv``: the non-dominated feasible evaluations (``front``, a mask over every
    evaluation's ``values``), by the first objective."""
    points = [(g.index, c, u) for g in generations for c, u in enumerate(g.u)]
    names = list(plan.spec.objective.names)
    rows = []
    for k in sorted(np.flatnonzero(front), key=lambda k: values[k][0]):
        g, c, u = points[k]
        rows.append([g, c, *(cell(x) for x in plan.space.decode(u)),
                     *(cell(float(x)) for x in values[k])])
    write_csv(path, ["generation", "candidate", *plan.space.columns, *names], rows)
    return path
