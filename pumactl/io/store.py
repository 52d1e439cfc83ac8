"""The on-disk record of a sweep's finished runs, written one atomic file per run.

``runs/<run_id>.json`` holds a run's metrics and status; ``timeseries/<run_id>.csv``
its full time series when kept. Each file is written under a temporary name
and renamed, so an interrupted sweep leaves only whole runs, and ``--resume``
skips exactly the runs whose record exists.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pumactl.io.files import read_regular_text, write_text
from pumactl.io.runs import write_timeseries
from pumactl.spec import PumactlError


class RunStore:
    """Finished-run records of one sweep folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.runs = folder / "runs"
        self.timeseries = folder / "timeseries"
        # the records this store wrote, as written: the aggregate reads them back without
        # the file system (10,000 runs: a second); the sweep holds every record then anyway
        self._written: dict[str, dict] = {}

    def create(self) -> None:
        self.runs.mkdir(parents=True, exist_ok=True)
        self.timeseries.mkdir(exist_ok=True)

    def finished(self, wanted: dict[str, bool]) -> set[str]:
        """The ids of ``wanted`` (run id -> its time series is kept) whose record is whole:
        it parses, names its own id, has a status and metrics, and, for a kept run,
        its time series file exists. Anything else is run again (and overwritten)."""
        done = set()
        for rid, keeps in wanted.items():
            path = self.runs / f"{rid}.json"
            try:
                record = json.loads(read_regular_text(path))
            except (OSError, UnicodeDecodeError, ValueError, PumactlError):
                continue  # missing, truncated, empty, foreign, or a FIFO: run it again
            if not (isinstance(record, dict) and record.get("run_id") == rid
                    and "status" in record and isinstance(record.get("metrics"), dict)):
                continue
            if keeps and not (self.timeseries / f"{rid}.csv").is_file():
                continue
            done.add(rid)
        return done

    def save(self, record: dict, series: tuple[np.ndarray, tuple[str, ...]] | None) -> None:
        """Write one run's record (and time series, with the names of its extra
        signals) atomically; the record goes last."""
        rid = record["run_id"]
        if series is not None:
            write_timeseries(self.timeseries / f"{rid}.csv", *series)  # atomic
        # one line, by json's C encoder (an indent takes its Python one: 1 ms a record,
        # a third of the parent's work in a large sweep, on the workers' cores)
        text = json.dumps(record, separators=(",", ":"))
        write_text(self.runs / f"{rid}.json", text + "\n")
        self._written[rid] = record

    def load(self, run_id: str) -> dict:
        """A run's record: the one this store wrote (handed over once: the caller may
        change it), else read from its file (a run that an earlier, resumed sweep
        finished). The two are the same values: a record holds JSON types only."""
        if run_id in self._written:
            return self._written.pop(run_id)
        return json.loads(read_regular_text(self.runs / f"{run_id}.json"))


def write_sweep_tables(folder: Path, header: list[str], rows: list[list[str]],
                       aggregate: dict) -> None:
    """``summary.csv`` and ``aggregate.json`` of a finished sweep, each atomically."""
    from pumactl.io.tables import write_csv

    write_csv(folder / "summary.csv", header, rows)
    write_text(folder / "aggregate.json", json.dumps(aggregate, indent=1) + "\n")
