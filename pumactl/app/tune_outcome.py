"""What a search returns (:func:`pumactl.app.tune.run_tune`) and ``TUNE.md`` renders
(:mod:`pumactl.app.tune_report`): its own module, so that neither imports the other."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pumactl.analysis import objective as obj


@dataclass
class TuneOutcome:
    folder: Path
    generations: int
    evaluations: int
    runs: int
    resumed: int                      # generations answered from the checkpoint
    best: dict                        # the best candidate's scenario overrides
    best_score: obj.Score | None
    held_out: obj.HeldOut | None
    seconds: float
    front: int | None = None          # several objectives: non-dominated evaluations
    files: list[Path] = field(default_factory=list)
    scores: list[obj.Score] = field(default_factory=list)  # every evaluation's, in order
