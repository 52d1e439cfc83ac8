"""The sweep's progress bar on stderr (when it is a terminal)."""

from __future__ import annotations

import time


class _progress:
    """A rich progress bar (runs done, rate, ETA), or nothing."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar = None
        self.task = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                                TextColumn("ETA"), TimeRemainingColumn(), transient=False)
            self.bar.__enter__()
        return self.on_start, self.on_done

    def on_start(self, total: int, pending: int) -> None:
        self.started = time.perf_counter()
        self.done = 0
        if self.bar is not None:
            self.task = self.bar.add_task("runs", total=pending, rate="")

    def on_done(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            rate = self.done / max(time.perf_counter() - self.started, 1e-9)
            self.bar.update(self.task, advance=n, rate=f"{rate:.1f} runs/s")

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)
