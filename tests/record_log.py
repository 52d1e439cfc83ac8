"""Sweep folders' record logs, for tests: the runs they hold, and a folder turned into an
older pumactl's (one ``runs/<id>.json`` per run) to test that it still resumes."""

from __future__ import annotations

import json
from pathlib import Path

from pumactl.batch.records import record_line
from pumactl.io.store import LEGACY, LOG, read_log


def recorded_ids(folder: Path) -> list[str]:
    """The run ids of every verified chunk of ``folder``'s log, in log order."""
    chunks, _, _ = read_log(Path(folder) / LOG)
    return [r["run_id"] for chunk in chunks for r in chunk]


def record_lines(folder: Path) -> list[str]:
    """The log's record lines (each with its own checksum), footers left out."""
    text = (Path(folder) / LOG).read_text()
    return [line for line in text.splitlines(keepends=True)
            if not line.startswith('{"chunk":')]


def as_legacy(folder: Path) -> list[Path]:
    """Rewrite ``folder``'s log as an older pumactl wrote its records: one file per run
    (sorted paths returned); the log is removed."""
    folder = Path(folder)
    runs = folder / LEGACY
    runs.mkdir(exist_ok=True)
    for line in record_lines(folder):
        record = json.loads(line)
        record.pop("sha256")
        (runs / f"{record['run_id']}.json").write_text(record_line(record))
    (folder / LOG).unlink()
    return sorted(runs.glob("*.json"))
