"""The one CSV writer: text rows (``summary.csv``, tables) and float arrays (time series).

Both write atomically (:func:`pumactl.io.files.write_with`) with ``\\n`` line ends,
so the same data always gives the same bytes.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pumactl.io.files import write_with


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    """A CSV table of ``rows`` (cells written with ``str``, ``None`` as empty), written
    as they are read: ``rows`` may be a generator."""
    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(["" if v is None else v for v in row] for row in rows)
    write_with(path, write)


def write_csv_tails(path: Path, header: Sequence[str],
                    rows: Iterable[tuple[Sequence[Any], str]]) -> None:
    """A CSV table whose rows are each some cells (quoted as :func:`write_csv` quotes
    them) and the CSV text of its remaining cells, given whole (a sweep's summary: its
    numbers formatted where each run was simulated). Written as ``rows`` are read."""
    def write(tmp: Path) -> None:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            csv.writer(fh, lineterminator="\n").writerow(header)
            line = io.StringIO()
            head = csv.writer(line, lineterminator="")
            for cells, tail in rows:
                line.seek(0)
                line.truncate()
                head.writerow(["" if v is None else v for v in cells])
                fh.write(f"{line.getvalue()},{tail}\n")
    write_with(path, write)


def write_dict_rows(path: Path, rows: Sequence[dict]) -> None:
    """A CSV table of dicts; the columns are every key, in order of first appearance."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    write_csv(path, keys, [[r.get(k) for k in keys] for r in rows])


def write_array(path: Path, header: Sequence[str], table: np.ndarray,
                fmt: str = "%.12g") -> None:
    """A float table (T, C) with a fixed format: 12 significant digits by default, so
    the same numbers always give a byte-identical file."""
    write_with(path, lambda tmp: np.savetxt(tmp, table, fmt=fmt, delimiter=",",
                                             header=",".join(header), comments=""))
