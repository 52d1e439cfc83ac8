"""The one executor layer: independent calls in this process, a process pool, or Dask.

``sweep``, ``reproduce`` (through its sweeps) and ``hdl-explore`` all send their
work through :func:`run_calls`: a list of ``(function, args)`` calls of plain,
picklable data, answered as ``(index, result)`` in the order they finish.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

from pumactl.spec.errors import PumactlError

EXECUTORS = ("process", "dask", "serial")
Call = tuple[Callable[..., Any], tuple]


@dataclass(frozen=True)
class Failed:
    """The result of a call that raised, when the caller asked to keep going."""

    error: str  # "ExceptionType: message"


def default_workers() -> int:
    return os.cpu_count() or 1


def run_calls(calls: Sequence[Call], *, executor: str = "process", workers: int | None = None,
              scheduler: str | None = None, keep_going: bool = False
              ) -> Iterator[tuple[int, Any]]:
    """Run ``calls`` and yield ``(index, result)`` as each finishes.

    Parameters
    ----------
    executor : {"process", "dask", "serial"}
        A local pool of spawned processes (the default), a Dask cluster, or in turn
        in this process.
    workers : int, optional
        Processes of the pool or of a Dask ``LocalCluster``; default: the core count.
    scheduler : str, optional
        A running Dask scheduler (``tcp://host:port``); implies ``executor="dask"``.
    keep_going : bool
        A call that raises yields :class:`Failed` instead of stopping the rest.
    """
    workers = workers or default_workers()
    with Session(executor, min(workers, max(1, len(calls))), scheduler) as session:
        yield from session.run(calls, keep_going=keep_going)


class Session:
    """An executor held open over several rounds of calls, so that a caller with many
    small rounds (the generations of ``pumactl tune``) starts its pool or cluster once.

    Use as a context manager; :meth:`run` is :func:`run_calls` on the open executor.
    An interrupted or failed round stops the pool's workers at once (finished calls
    were already yielded), and the session is closed.
    """

    def __init__(self, executor: str = "process", workers: int | None = None,
                 scheduler: str | None = None) -> None:
        if scheduler:
            executor = "dask"
        if executor not in EXECUTORS:
            raise PumactlError(f"--executor: must be one of {', '.join(EXECUTORS)}, "
                               f"got {executor!r}")
        self.executor, self.workers, self.scheduler = executor, workers or default_workers(), \
            scheduler
        self._pool: ProcessPoolExecutor | None = None
        self._client = self._cluster = None

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, calls: Sequence[Call], *, keep_going: bool = False
            ) -> Iterator[tuple[int, Any]]:
        if self.executor == "serial":
            yield from _serial(calls, keep_going)
        elif self.executor == "process":
            yield from self._run_pool(calls, keep_going)
        else:
            yield from self._run_dask(calls, keep_going)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def _run_pool(self, calls, keep_going: bool) -> Iterator[tuple[int, Any]]:
        if self._pool is None:
            # spawn: workers start clean, with no state inherited from the parent
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=get_context("spawn"),
                initializer=_die_with_parent, initargs=(os.getpid(),))
        pool = self._pool
        try:
            yield from _windowed(calls, 2 * self.workers, lambda fn, args:
                                 pool.submit(_call, fn, args, keep_going), _first_done)
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) or failed: stop the workers now rather than
            # let them finish calls nobody will save (the finished ones already are).
            self._pool = None
            processes = list(getattr(pool, "_processes", {}).values())  # no public handle
            pool.shutdown(wait=False, cancel_futures=True)
            for process in processes:
                process.terminate()
            for process in processes:
                process.join(timeout=5)
            raise

    def _run_dask(self, calls, keep_going: bool) -> Iterator[tuple[int, Any]]:
        try:
            from distributed import Client, LocalCluster
            from distributed import as_completed as dask_completed
        except ImportError:
            raise PumactlError("the dask executor needs Dask: pip install 'pumactl[dask]'"
                               ) from None
        if self._client is None:
            if self.scheduler:
                self._client = Client(self.scheduler, timeout=connect_timeout())
            else:
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                             processes=True, host="127.0.0.1",
                                             dashboard_address=None)
                self._client = Client(self._cluster)
        client = self._client
        threads = sum(client.nthreads().values()) or self.workers
        finished = dask_completed()

        def submit(fn, args):
            future = client.submit(_call, fn, args, keep_going, pure=False)
            finished.add(future)
            return future

        # a window of two calls per worker thread: the workers never wait for the next
        # call, and neither the scheduler nor the workers hold more than that (a finished
        # future is released as soon as its result is read: its data leaves the cluster)
        yield from _windowed(calls, 2 * threads, submit, lambda pending: [next(finished)])

CONNECT_TIMEOUT = 10.0  # s: a Dask scheduler that has not answered by then is not there
CONNECT_TIMEOUT_ENV = "PUMACTL_CONNECT_TIMEOUT"
HANDSHAKE_LIMIT = 1 << 20  # bytes: a Dask handshake is well under a kilobyte


def connect_timeout() -> float:
    """Seconds to wait for a Dask scheduler: ``PUMACTL_CONNECT_TIMEOUT``, else 10.

    Raises
    ------
    PumactlError
        The variable is not a number of seconds from 0.1 to 3600.
    """
    import os

    text = os.environ.get(CONNECT_TIMEOUT_ENV, "").strip()
    if not text:
        return CONNECT_TIMEOUT
    try:
        seconds = float(text)
    except ValueError:
        seconds = math.nan
    if not 0.1 <= seconds <= 3600:
        raise PumactlError(f"{CONNECT_TIMEOUT_ENV}={text!r}: expected seconds from 0.1 to 3600")
    return seconds


def _read_exactly(sock, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("it closed the connection")
        data += chunk
    return data


def probe_scheduler(address: str, timeout: float | None = None) -> None:
    """Check that ``address`` is a Dask scheduler, within ``timeout`` s in all (default
    :func:`connect_timeout`), without handing it to Dask.

    A Dask peer writes its handshake as soon as a connection is accepted: an 8-byte
    length, then its frames (a frame count and each frame's length, 8 bytes each).
    This reads that much, bounded, so that a port that accepts and never speaks (a
    stuck process) fails in the stated time, and one that speaks something else (an
    HTTP dashboard, a proxy) fails by what it said, not by Dask allocating the
    exabytes its first bytes would mean.

    Raises
    ------
    PumactlError
        One line: the address is malformed, unreachable, silent, or not Dask.
    """
    import socket
    import struct
    import time
    from urllib.parse import urlparse

    limit = connect_timeout() if timeout is None else timeout
    parsed = urlparse(address if "://" in address else f"tcp://{address}")
    try:
        port = parsed.port
    except ValueError:
        port = None
    if parsed.scheme not in ("tcp", "tls") or not parsed.hostname or not port:
        raise PumactlError(f"--scheduler: expected tcp://HOST:PORT with a port from 1 to "
                           f"65535, got {address!r}")
    where = f"--scheduler: {address}"
    deadline = time.monotonic() + limit
    try:
        with socket.create_connection((parsed.hostname, port), timeout=limit) as sock:
            if parsed.scheme == "tls":
                return  # a TLS peer speaks only after its handshake: Dask checks it
            sock.settimeout(max(0.01, deadline - time.monotonic()))
            (size,) = struct.unpack("Q", _read_exactly(sock, 8))
            if not 16 <= size <= HANDSHAKE_LIMIT:
                raise ValueError(f"its first bytes announce a {size:,}-byte message")
            body = _read_exactly(sock, min(size, 16))
            (frames,) = struct.unpack("Q", body[:8])
            if not 1 <= frames <= 64:
                raise ValueError(f"its first message has {frames:,} frames")
    except TimeoutError:
        raise PumactlError(f"{where} accepted the connection but sent no Dask handshake in "
                           f"{limit:g} s (not a Dask scheduler, or stuck); nothing was "
                           f"written; the wait is {CONNECT_TIMEOUT_ENV}") from None
    except ValueError as err:
        raise PumactlError(f"{where} does not speak Dask's protocol ({err}); is it the "
                           "scheduler's port, not its dashboard's?; nothing was written"
                           ) from None
    except OSError as err:
        raise PumactlError(f"{where}: cannot reach the Dask scheduler "
                           f"({err.strerror or err}); nothing was written") from None


def _first_done(pending) -> list:
    from concurrent.futures import FIRST_COMPLETED, wait

    return list(wait(pending, return_when=FIRST_COMPLETED)[0])


def _windowed(calls: Sequence[Call], window: int, submit: Callable,
              first_done: Callable) -> Iterator[tuple[int, Any]]:
    """Run ``calls`` with at most ``window`` in flight, yielding ``(index, result)`` as
    each finishes. ``submit(fn, args)`` starts one and returns its future;
    ``first_done(pending)`` waits for and returns finished futures of ``pending`` (the
    futures in flight). A future is dropped once read, so that neither its arguments nor
    its result outlive the caller's use of them."""
    pending: dict = {}  # future -> call index
    following = iter(range(len(calls)))

    def top_up() -> None:
        for i in following:
            fn, args = calls[i]
            pending[submit(fn, args)] = i
            if len(pending) >= window:
                return

    top_up()
    while pending:
        for future in first_done(pending):
            i = pending.pop(future)
            result = future.result()
            release = getattr(future, "release", None)
            if release is not None:  # a Dask future: its data leaves the cluster now
                release()
            top_up()  # the next call starts before the caller handles this result
            yield i, result


def _call(fn, args, keep_going: bool):
    if not keep_going:
        return fn(*args)
    try:
        return fn(*args)
    except Exception as err:  # noqa: BLE001 - one broken call must not lose the others
        return Failed(f"{type(err).__name__}: {err}")


def _serial(calls, keep_going) -> Iterator[tuple[int, Any]]:
    for i, (fn, args) in enumerate(calls):
        yield i, _call(fn, args, keep_going)


def _die_with_parent(parent: int) -> None:
    """Worker initializer: end this worker when the process that started it ends, even
    by SIGKILL, so that a killed sweep leaves no orphan computing on (and no 100 MB
    process) behind. Linux's PR_SET_PDEATHSIG does it at once; a watcher thread that
    polls the parent's pid is the portable fallback (within half a second)."""
    import signal as _signal
    import threading

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, _signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    # Ctrl-C goes to the whole process group: the parent decides what happens, so a
    # worker ignores SIGINT instead of printing a traceback of its own.
    _signal.signal(_signal.SIGINT, _signal.SIG_IGN)
    if os.getppid() != parent:  # the parent died before the handler was in place
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()
