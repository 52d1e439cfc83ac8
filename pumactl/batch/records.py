"""A sweep's finished runs in the two forms it keeps: log lines and a column table.

A worker answers a chunk of runs with a :class:`Chunk`: every run's record already as
its line of the record log (:func:`record_line`: compact JSON with its own checksum),
its ``summary.csv`` numbers as CSV text (:func:`summary_cells`) and its numbers as
arrays. The parent then appends the lines to the log as they are
and puts the arrays into a :class:`RunTable`, one row per run of the plan, from which
``summary.csv``, ``aggregate.json``, the bound checks and the figures are made. So the
parent neither builds nor encodes a record per run, and what it holds in memory per run
is 34 bytes (flags, and where its summary cells are: the metrics and the cells go to
files), not a tree of Python objects (20 KB).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pumactl.analysis.metrics import DEFINITIONS, flatten


def _compact(record: dict) -> str:
    return json.dumps(record, separators=(",", ":"))


def checksum(record: dict) -> str:
    """The SHA-256 of a record's compact JSON (without its ``sha256`` key): what its log
    line carries (:func:`record_line`) and what a reader checks."""
    return hashlib.sha256(_compact(record).encode()).hexdigest()


def record_line(record: dict) -> str:
    """A record as its log line: compact JSON (json's C encoder) with its own
    :func:`checksum` appended as the last key."""
    text = _compact(record)
    digest = hashlib.sha256(text.encode()).hexdigest()  # checksum(record), encoded once
    return f'{text[:-1]},"sha256":"{digest}"}}\n'


@dataclass(frozen=True)
class Chunk:
    """One finished chunk of runs, as a worker sends it back (plain, picklable data).

    Attributes
    ----------
    lines : bytes
        Every run's :func:`record_line`, in the chunk's order (UTF-8).
    metrics : ndarray, shape (n, C)
        Each run's flat metrics (:func:`pumactl.analysis.metrics.flatten`'s order), NaN
        where undefined.
    diverged : ndarray of bool, shape (n,)
    diverged_time : ndarray, shape (n,)
        s; NaN for a run that did not diverge.
    diverged_joint : ndarray of int, shape (n,)
        1-based; 0 for a run that did not diverge.
    series : tuple of (int, ndarray, tuple of str)
        ``(position in the chunk, table, extras)`` of each run whose time series is kept.
    cells : bytes
        Each run's last cells of its ``summary.csv`` row (:func:`summary_cells`), one
        line a run (formatted where the run was simulated: 46 numbers a run).
    """

    lines: bytes
    metrics: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray
    diverged_joint: np.ndarray
    series: tuple = ()
    cells: bytes = b""

    @property
    def runs(self) -> int:
        return len(self.diverged)

    def records(self) -> list[dict]:
        """The chunk's records as dicts, in order (their ``sha256`` key removed)."""
        out = []
        for line in self.lines.splitlines():
            record = json.loads(line)
            record.pop("sha256")
            out.append(record)
        return out

    @classmethod
    def of(cls, records: Sequence[dict], series: tuple = (), *, lines: bool = True) -> Chunk:
        """The chunk of ``records`` (each a run's full record: id, index, group, sample,
        values, status, divergence, metrics, plant constants); ``lines=False`` leaves
        :attr:`lines` empty (records read back from the log: only their numbers)."""
        flats = [list(flatten(r).values()) for r in records]
        width = len(flats[0]) if flats else 0
        metrics = np.array([[np.nan if v is None else v for v in f] for f in flats],
                           dtype=float).reshape(len(records), width)
        divergence = [r["divergence"] or {} for r in records]
        text = "".join(map(record_line, records)) if lines else ""
        diverged = np.array([r["status"] == "diverged" for r in records], dtype=bool)
        times = np.array([d.get("time", np.nan) for d in divergence], dtype=float)
        joints = np.array([d.get("joint", 0) for d in divergence], dtype=np.int64)
        cells = "".join(summary_cells(*row) + "\n" for row in zip(
            diverged.tolist(), times.tolist(), joints.tolist(), metrics.tolist(), strict=True))
        return cls(text.encode(), metrics, diverged, times, joints, tuple(series),
                   cells.encode())


def summary_cells(diverged: bool, time: float, joint: int, metrics: list[float]) -> str:
    """The last cells of a run's ``summary.csv`` row as CSV text: its status, where it
    diverged, then every flat metric (NaN, undefined: an empty cell). None of them ever
    needs quoting."""
    head = f"diverged,{_number(time)},{joint}" if diverged else "ok,,"
    return head + "".join(["," + format(v, ".12g") if v == v else "," for v in metrics])


def _number(x: float) -> str:
    return format(x, ".12g") if x == x else ""


class RunTable:
    """Every run of a sweep as one row of numbers, by the run's index in its plan.

    The flags, divergences and where each run's summary cells are in their file are
    arrays in memory (34 bytes a run). The metrics, C
    float64 columns (46 for three joints), go to an anonymous file laid out column by
    column: a 100,000-run sweep's 35 MiB of them are not held in memory, and a reader
    takes one column at a time (the aggregate, the bounds, the figures); the summary's
    cells are read a block of runs at a time.

    Parameters
    ----------
    runs : int
        The plan's run count N.
    folder : path, optional
        Where the metrics' file is made (the sweep's folder; default: the system's
        temporary folder). It has no name and is gone when the table is closed or
        this process ends, however it ends.

    Attributes
    ----------
    diverged, diverged_time, diverged_joint : ndarray, shape (N,)
        As in :class:`Chunk`.
    filled : ndarray of bool, shape (N,)
    columns : int
        C, set by the first rows put (0 before).
    """

    def __init__(self, runs: int, folder=None) -> None:
        self.runs = runs
        self.columns = 0
        self.diverged = np.zeros(runs, dtype=bool)
        self.diverged_time = np.full(runs, np.nan)
        self.diverged_joint = np.zeros(runs, dtype=np.int64)
        self.filled = np.zeros(runs, dtype=bool)
        self._file = tempfile.TemporaryFile(dir=folder)
        # each run's summary cells, appended as chunks arrive: where, and how long
        self._cells = tempfile.TemporaryFile(dir=folder)
        self._cells_end = 0
        self.cells_at = np.zeros(runs, dtype=np.int64)
        self.cells_length = np.zeros(runs, dtype=np.int64)

    def close(self) -> None:
        self._file.close()
        self._cells.close()

    def __enter__(self) -> RunTable:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def joints(self) -> int:
        """Joints of the sweep's arm, from the metric columns (3 before any row)."""
        return (self.columns - 1) // len(DEFINITIONS) if self.columns else 3

    def put(self, rows: Sequence[int] | np.ndarray, chunk: Chunk) -> None:
        """Fill rows ``rows`` (the chunk's runs' plan indices, in chunk order)."""
        rows = np.asarray(rows, dtype=np.int64)
        if not len(rows):
            return
        width = chunk.metrics.shape[1]
        if self.columns == 0:
            self.columns = width
        if width != self.columns:
            raise ValueError(f"a chunk with {width} metric columns in a sweep of "
                             f"{self.columns}: one sweep, one joint count")
        self.diverged[rows] = chunk.diverged
        self.diverged_time[rows] = chunk.diverged_time
        self.diverged_joint[rows] = chunk.diverged_joint
        self.filled[rows] = True
        lengths = np.fromiter(map(len, chunk.cells.split(b"\n")[:-1]), dtype=np.int64,
                              count=len(rows))
        spans = lengths + 1  # each line's newline
        self.cells_at[rows] = self._cells_end + np.cumsum(spans) - spans
        self.cells_length[rows] = lengths
        _write_at(self._cells.fileno(), chunk.cells, self._cells_end)
        self._cells_end += len(chunk.cells)
        order = np.argsort(rows, kind="stable")
        rows, metrics = rows[order], chunk.metrics[order]
        # each stretch of consecutive rows is one write per column
        cuts = np.flatnonzero(np.diff(rows) != 1) + 1
        fd = self._file.fileno()
        for lo, hi in zip(np.r_[0, cuts], np.r_[cuts, len(rows)], strict=True):
            for c in range(width):
                data = np.ascontiguousarray(metrics[lo:hi, c]).tobytes()
                _write_at(fd, data, (c * self.runs + int(rows[lo])) * 8)

    def put_records(self, rows: Sequence[int], records: Sequence[dict]) -> None:
        """Fill rows ``rows`` from records read back from a log (a resumed sweep)."""
        self.put(rows, Chunk.of(records, lines=False))

    def cells(self, start: int, stop: int) -> list[str]:
        """The summary cells (:func:`summary_cells`) of runs ``start`` to ``stop - 1``."""
        fd = self._cells.fileno()
        return [_read_at(fd, int(n), int(at)).decode() for at, n in
                zip(self.cells_at[start:stop], self.cells_length[start:stop], strict=True)]

    def column(self, c: int) -> np.ndarray:
        """Metric column ``c`` of every run, shape (N,) (NaN: undefined)."""
        return self._read(c, 0, self.runs)

    def _read(self, c: int, start: int, stop: int) -> np.ndarray:
        size = (stop - start) * 8
        data = _read_at(self._file.fileno(), size, (c * self.runs + start) * 8)
        return np.frombuffer(data, dtype=np.float64).copy()


def _write_at(fd: int, data: bytes, offset: int) -> None:
    view = memoryview(data)
    while view:
        n = os.pwrite(fd, view, offset)
        view, offset = view[n:], offset + n


def _read_at(fd: int, size: int, offset: int) -> bytes:
    parts = []
    while size:
        part = os.pread(fd, size, offset)
        if not part:
            raise OSError(f"the run table's file ended {size} bytes early")
        parts.append(part)
        size, offset = size - len(part), offset + len(part)
    return b"".join(parts)
