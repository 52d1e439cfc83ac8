"""The on-disk record of a sweep's finished runs, written one atomic file per run.

``runs/<run_id>.json`` holds a run's metrics and status; ``timeseries/<run_id>.csv``
its full time series when kept. Each file is written under a temporary name
and renamed, so an interrupted sweep leaves only whole runs, and ``--resume``
skips exactly the runs whose record exists.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from pumactl.io import write_timeseries


class RunStore:
    """Finished-run records of one sweep folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.runs = folder / "runs"
        self.timeseries = folder / "timeseries"

    def create(self) -> None:
        self.runs.mkdir(parents=True, exist_ok=True)
        self.timeseries.mkdir(exist_ok=True)

    def finished(self) -> set[str]:
        """Run ids with a complete record."""
        if not self.runs.is_dir():
            return set()
        return {p.stem for p in self.runs.glob("*.json")}

    def save(self, record: dict, series: tuple[np.ndarray, tuple[str, ...]] | None) -> None:
        """Write one run's record (and time series, with the names of its extra
        signals) atomically; the record goes last."""
        rid = record["run_id"]
        if series is not None:
            tmp = self.timeseries / f".{rid}.csv.tmp"
            write_timeseries(tmp, *series)
            os.replace(tmp, self.timeseries / f"{rid}.csv")
        tmp = self.runs / f".{rid}.json.tmp"
        tmp.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, self.runs / f"{rid}.json")

    def load(self, run_id: str) -> dict:
        return json.loads((self.runs / f"{run_id}.json").read_text(encoding="utf-8"))
