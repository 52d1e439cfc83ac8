"""The on-disk record of a sweep's finished runs: one log of verified chunks.

``records.jsonl`` holds every finished run's record (its metrics and status), one JSON
object per line, written a chunk at a time: a chunk's record lines, then one footer
line ``{"chunk": {"index": k, "runs": n, "sha256": ...}}`` whose digest is the SHA-256
of exactly those lines' bytes. A chunk is appended in one write and synced, and
``--resume`` keeps only whole, verified chunks:

- a chunk without its footer (the sweep stopped while writing it), whose footer's count
  or digest disagrees with its lines, or with a line that does not parse, is not trusted
  at all: every run of it is run again (and the cut-off tail of the log removed first);
- each record also carries ``sha256``, the SHA-256 of its own compact JSON without that
  key, and every field is checked on read (:func:`check_record`): its id, a known
  status, finite numbers or null where metrics are, lists of the right length; so that
  even a chunk whose digests were recomputed after an edit never brings a NaN or a
  nonsense status into a summary.

``timeseries/<run_id>.csv`` holds a run's full time series when kept, each file written
under a temporary name and renamed. A sweep folder of an older pumactl, one file per
run (``runs/<run_id>.json``), still resumes: those records are verified as they were
and kept; new chunks go to the log. :func:`read_record` reads one run's record.

A chunk or record that fails is run again, with one line saying how many and why (the
first).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable
from pathlib import Path

from pumactl.batch.records import Chunk, checksum
from pumactl.io.files import read_regular_text, write_text, write_with
from pumactl.io.runs import write_timeseries
from pumactl.spec import PumactlError

STATUSES = ("ok", "diverged")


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
    if stated != checksum(body):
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


LOG = "records.jsonl"
LEGACY = "runs"  # the one-file-per-run records of an older pumactl


def _footer(line: bytes):
    """The footer of a chunk, ``(index, runs, sha256)``, or None if ``line`` is a record."""
    if not line.startswith(b'{"chunk":'):
        return None
    try:
        body = json.loads(line)["chunk"]
        return int(body["index"]), int(body["runs"]), str(body["sha256"])
    except (ValueError, KeyError, TypeError):
        return ("bad",)


def read_log(path: Path) -> tuple[list[list[dict]], list[bytes], list[str]]:
    """The verified chunks of a record log, their bytes, and why the others failed (a
    chunk cut off at the end, while it was written, among them).

    Returns
    -------
    chunks : list of list of dict
        Each verified chunk's records (the ``sha256`` key removed), in log order.
    raw : list of bytes
        Each verified chunk's lines, its footer included, as in the log.
    failed : list of str
        One reason per chunk that failed (``"chunk 3: ..."``).
    """
    try:
        data = read_regular_text(path).encode()
    except FileNotFoundError:
        return [], [], []
    except (OSError, UnicodeDecodeError, PumactlError) as err:
        # a FIFO or a device planted in its place, or not text: nothing in it is trusted
        return [], [], [f"the log is not a readable text file ({type(err).__name__})"]
    chunks: list[list[dict]] = []
    raws: list[bytes] = []
    failed: list[str] = []
    lines: list[bytes] = []
    for line in data.splitlines(keepends=True):
        footer = _footer(line) if line.endswith(b"\n") else None
        if footer is None:
            lines.append(line)
            continue
        block, lines = lines, []
        why = _check_chunk(block, footer)
        if isinstance(why, str):
            failed.append(why)
        else:
            chunks.append(why)
            raws.append(b"".join(block) + line)
    if lines:
        failed.append(f"a chunk cut off after {len(lines)} line(s) (the sweep stopped "
                      "while writing it)")
    return chunks, raws, failed


def _check_chunk(block: list[bytes], footer: tuple) -> list[dict] | str:
    """A chunk's records, or why it is not a whole, verified chunk."""
    if len(footer) != 3:
        return "a chunk footer that does not parse"
    index, runs, digest = footer
    if runs != len(block):
        return f"chunk {index}: its footer counts {runs} runs, it holds {len(block)}"
    if hashlib.sha256(b"".join(block)).hexdigest() != digest:
        return f"chunk {index}: its checksum does not match its records"
    records = []
    for raw in block:
        try:
            record = json.loads(raw)
        except (ValueError, RecursionError):
            return f"chunk {index}: a record that is not JSON"
        rid = record.get("run_id") if isinstance(record, dict) else None
        why = check_record(record, rid)
        if why:
            return f"chunk {index}: run {rid}: {why}"
        record.pop("sha256")
        records.append(record)
    return records


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    write_with(path, lambda tmp: tmp.write_bytes(data))


def read_record(folder: Path, run_id: str) -> dict:
    """The verified record of run ``run_id`` of the sweep in ``folder`` (its
    ``summary.csv`` names every run's id): from the log, or an older pumactl's
    ``runs/<id>.json``.

    Raises
    ------
    PumactlError
        No verified record of that run.
    """
    store = RunStore(Path(folder))
    if run_id not in store.finished({run_id: False}):
        raise PumactlError(f"{folder}: no verified record of run {run_id!r}"
                           + (f"; {store.damage_line()}" if store.damaged else ""))
    return store.load(run_id)


class RunStore:
    """Finished-run records of one sweep folder (see the module doc)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.log = folder / LOG
        self.runs = folder / LEGACY
        self.timeseries = folder / "timeseries"
        self._verified: dict[str, dict] = {}   # what finished() read and verified
        self._chunks = 0                       # chunks in the log (the next one's index)
        # what the last finished() found there but refused: (where, why)
        self.damaged: list[tuple[Path, str]] = []

    def create(self) -> None:
        self.timeseries.mkdir(parents=True, exist_ok=True)

    def has_records(self) -> bool:
        """Whether any run's record is on disk (a sweep stopped before that leaves no
        folder)."""
        return (self.log.exists() and self.log.stat().st_size > 0) or \
            any(self.runs.glob("*.json"))

    def finished(self, wanted: dict[str, bool] | Iterable[tuple[str, bool]]) -> set[str]:
        """The ids of ``wanted`` (run id -> its time series is kept, or such pairs, read
        only when the folder holds records) whose record is whole and verified and, for a
        kept run, whose time series file exists. Anything else is run again;
        :attr:`damaged` then lists what was there but failed, with why. A chunk cut off
        at the end of the log is removed from it here."""
        self.damaged = []
        records: dict[str, dict] = {}
        if self.runs.is_dir():  # an older pumactl's files, looked up by the ids wanted
            wanted = dict(wanted)
            records.update(self._legacy(wanted))
        chunks, raws, failed = read_log(self.log)
        self.damaged += [(self.log, why) for why in failed]
        for chunk in chunks:
            for record in chunk:
                records[record["run_id"]] = record   # a run redone later: its last record
        self._chunks = len(chunks)
        if failed:  # the log keeps only verified chunks; the others' runs are run again
            write_bytes(self.log, b"".join(raws))
        done = set()
        pairs = wanted.items() if isinstance(wanted, dict) else wanted
        for rid, keeps in pairs if records else ():
            if rid in records and not (keeps and
                                       not (self.timeseries / f"{rid}.csv").is_file()):
                done.add(rid)
        self._verified = {rid: records[rid] for rid in done}
        return done

    def _legacy(self, wanted: dict[str, bool]) -> dict[str, dict]:
        """The verified records of an older pumactl's ``runs/<id>.json`` files."""
        out = {}
        for rid in wanted:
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
            record.pop("sha256")
            out[rid] = record
        return out

    def damage_line(self) -> str:
        """One line for the records :meth:`finished` found damaged (``""`` if none)."""
        if not self.damaged:
            return ""
        path, why = self.damaged[0]
        more = f" (and {len(self.damaged) - 1} more)" if len(self.damaged) > 1 else ""
        where = path.name if path == self.log else f"{LEGACY}/{path.name}"
        return (f"warning: {len(self.damaged)} record(s) or chunk(s) in {self.folder} failed "
                f"verification and their runs are run again; the first, {where}: {why}{more}")

    def save(self, run_ids: list[str], chunk: Chunk) -> None:
        """Write a finished chunk: its kept time series (each atomically), then its record
        lines and their footer, appended to the log in one write. After this returns,
        its runs are done for ``--resume`` (a killed sweep keeps them; the log is synced
        to the disk at :meth:`close`, not per chunk, which cost 17 ms a chunk here: a
        power cut may take the last chunks before it, which resume then finds cut off
        or missing and runs again). ``run_ids``: the chunk's runs, in its order."""
        for position, table, extras in chunk.series:
            write_timeseries(self.timeseries / f"{run_ids[position]}.csv", table, extras)
        if not chunk.runs:
            return
        footer = json.dumps({"chunk": {"index": self._chunks, "runs": chunk.runs,
                                       "sha256": hashlib.sha256(chunk.lines).hexdigest()}},
                            separators=(",", ":"))
        data = chunk.lines + footer.encode() + b"\n"
        fd = os.open(self.log, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        self._chunks += 1

    def close(self) -> None:
        """Sync the log to the disk (the sweep's end)."""
        if self.log.exists():
            fd = os.open(self.log, os.O_RDONLY | os.O_CLOEXEC)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def read(self, run_ids: list[str]) -> list[dict]:
        """The verified records of ``run_ids`` of a finished sweep's folder, in order
        (the readers of a sweep another command ran: reproduce, the figures).

        Raises
        ------
        PumactlError
            A run without a verified record.
        """
        self.finished(dict.fromkeys(run_ids, False))
        return [self.load(rid) for rid in run_ids]

    def load(self, run_id: str) -> dict:
        """The record of a run that :meth:`finished` read and verified (handed over once:
        the caller may change it).

        Raises
        ------
        PumactlError
            No such record: the folder changed since :meth:`finished` read it.
        """
        try:
            return self._verified.pop(run_id)
        except KeyError:
            raise PumactlError(f"{self.folder}: run {run_id} has no record; the sweep folder "
                               "was changed during the sweep: run it again with --resume"
                               ) from None


def write_sweep_tables(folder: Path, header: list[str],
                       rows: Iterable[tuple[list[str], str]], aggregate: dict) -> None:
    """``summary.csv`` and ``aggregate.json`` of a finished sweep, each atomically
    (``rows``, :func:`pumactl.batch.aggregate.summary_table`'s, streamed into the file as
    they are made)."""
    from pumactl.io.tables import write_csv_tails

    write_csv_tails(folder / "summary.csv", header, rows)
    write_text(folder / "aggregate.json", json.dumps(aggregate, indent=1) + "\n")
