"""The on-disk record of a sweep's finished runs, written one atomic file per run.

``runs/<run_id>.json`` holds a run's metrics and status; ``timeseries/<run_id>.csv``
its full time series when kept. Each file is written under a temporary name
and renamed, so an interrupted sweep leaves only whole runs, and ``--resume``
skips exactly the runs whose record is whole and verified:

- a record carries ``sha256``, the SHA-256 of its own compact JSON without that key
  (the bytes before it in the file), so an edited or damaged record is seen;
- every field is checked on read (:func:`check_record`): its id, a known status, finite
  numbers or null where metrics are, lists of the right length; so that even a record
  whose checksum was recomputed after an edit never brings a NaN or a nonsense status
  into a summary.

A record that fails is run again, with one line saying how many and why (the first).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from pumactl.io.files import read_regular_text, write_text
from pumactl.io.runs import write_timeseries
from pumactl.spec import PumactlError

STATUSES = ("ok", "diverged")


def _checksum(record: dict) -> str:
    return hashlib.sha256(json.dumps(record, separators=(",", ":")).encode()).hexdigest()


def _finite_or_null(x) -> bool:
    return x is None or (isinstance(x, int | float) and not isinstance(x, bool)
                         and math.isfinite(x))


def check_record(record, run_id: str) -> str:
    """Why ``record`` (a parsed ``runs/<id>.json``) is not a whole, verified record of run
    ``run_id``; ``""`` when it is.

    Checks the checksum first, then every field a reader uses, so that a record edited
    and re-checksummed is refused by what it says, not only by how it was written.
    """
    if not isinstance(record, dict):
        return "not a JSON object"
    body = dict(record)
    stated = body.pop("sha256", None)
    if not isinstance(stated, str):
        return "it has no checksum (written by an older pumactl, or edited)"
    if stated != _checksum(body):
        return "its checksum does not match its content"
    if body.get("run_id") != run_id:
        return f"it names run {body.get('run_id')!r}"
    if body.get("status") not in STATUSES:
        return f"status {body.get('status')!r} is not one of {', '.join(STATUSES)}"
    for key in ("index", "group", "sample"):
        if key in body and not (isinstance(body[key], int) and not isinstance(body[key], bool)
                                and body[key] >= 0):
            return f"{key} {body[key]!r} is not a count"
    metrics = body.get("metrics")
    if not isinstance(metrics, dict) or metrics.get("status") != body["status"]:
        return "its metrics are missing or disagree with its status"
    if not _finite_or_null(metrics.get("rms_error")):
        return f"rms_error {metrics.get('rms_error')!r} is not a finite number"
    if body["status"] == "ok" and metrics.get("rms_error") is None:
        return "a finished run without rms_error"
    joints = metrics.get("joints")
    if not isinstance(joints, dict) or not joints:
        return "its per-joint metrics are missing"
    width = None
    for name, values in joints.items():
        if not (isinstance(values, list) and values and all(map(_finite_or_null, values))):
            return f"metric {name!r} is not a list of finite numbers"
        if width is not None and len(values) != width:
            return f"metric {name!r} has {len(values)} joints, the others {width}"
        width = len(values)
    params = body.get("plant_params")
    if params is not None and not (isinstance(params, list) and
                                   all(isinstance(x, int | float) and math.isfinite(x)
                                       for x in params)):
        return "its plant parameters are not finite numbers"
    divergence = body.get("divergence")
    if body["status"] == "diverged" and not isinstance(divergence, dict):
        return "a diverged run without its divergence"
    return ""


class RunStore:
    """Finished-run records of one sweep folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.runs = folder / "runs"
        self.timeseries = folder / "timeseries"
        # the records this store wrote, as written: the aggregate reads them back without
        # the file system (10,000 runs: a second); the sweep holds every record then anyway
        self._written: dict[str, dict] = {}
        # what the last finished() found there but refused: (path, why)
        self.damaged: list[tuple[Path, str]] = []

    def create(self) -> None:
        self.runs.mkdir(parents=True, exist_ok=True)
        self.timeseries.mkdir(exist_ok=True)

    def finished(self, wanted: dict[str, bool]) -> set[str]:
        """The ids of ``wanted`` (run id -> its time series is kept) whose record is whole
        and verified (:func:`check_record`) and, for a kept run, whose time series file
        exists. Anything else is run again (and overwritten); :attr:`damaged` then lists
        the records that were there but failed, with why."""
        done = set()
        self.damaged = []
        for rid, keeps in wanted.items():
            path = self.runs / f"{rid}.json"
            if not path.exists() and not path.is_symlink():
                continue  # not run yet
            try:
                record = json.loads(read_regular_text(path))
            except (OSError, UnicodeDecodeError, ValueError, PumactlError,
                    RecursionError) as err:
                # truncated, empty, foreign, nested past reason, or a FIFO: run it again
                self.damaged.append((path, f"not readable JSON ({type(err).__name__})"))
                continue
            why = check_record(record, rid)
            if why:
                self.damaged.append((path, why))
                continue
            if keeps and not (self.timeseries / f"{rid}.csv").is_file():
                continue
            done.add(rid)
        return done

    def damage_line(self) -> str:
        """One line for the records :meth:`finished` found damaged (``""`` if none)."""
        if not self.damaged:
            return ""
        path, why = self.damaged[0]
        more = f" (and {len(self.damaged) - 1} more)" if len(self.damaged) > 1 else ""
        return (f"warning: {len(self.damaged)} run record(s) in {self.runs} failed "
                f"verification and are run again; the first, {path.name}: {why}{more}")

    def save(self, record: dict, series: tuple[np.ndarray, tuple[str, ...]] | None) -> None:
        """Write one run's record (and time series, with the names of its extra
        signals) atomically; the record goes last."""
        rid = record["run_id"]
        if series is not None:
            write_timeseries(self.timeseries / f"{rid}.csv", *series)  # atomic
        # one line, by json's C encoder (an indent takes its Python one: 1 ms a record,
        # a third of the parent's work in a large sweep, on the workers' cores); the
        # checksum covers exactly these bytes, and is appended as the last key
        text = json.dumps(record, separators=(",", ":"))
        digest = hashlib.sha256(text.encode()).hexdigest()
        write_text(self.runs / f"{rid}.json", f'{text[:-1]},"sha256":"{digest}"}}\n')
        self._written[rid] = record

    def load(self, run_id: str) -> dict:
        """A run's record: the one this store wrote (handed over once: the caller may
        change it), else read from its file (a run that an earlier, resumed sweep
        finished). The two are the same values: a record holds JSON types only."""
        if run_id in self._written:
            return self._written.pop(run_id)
        path = self.runs / f"{run_id}.json"
        try:
            record = json.loads(read_regular_text(path))
        except (UnicodeDecodeError, ValueError, RecursionError):
            record = None
        why = check_record(record, run_id)
        if why:  # changed since the resume verified it
            raise PumactlError(f"{path}: {why}; the sweep folder was changed during the sweep: "
                               "run it again with --resume")
        record.pop("sha256")
        return record


def write_sweep_tables(folder: Path, header: list[str], rows: list[list[str]],
                       aggregate: dict) -> None:
    """``summary.csv`` and ``aggregate.json`` of a finished sweep, each atomically."""
    from pumactl.io.tables import write_csv

    write_csv(folder / "summary.csv", header, rows)
    write_text(folder / "aggregate.json", json.dumps(aggregate, indent=1) + "\n")
