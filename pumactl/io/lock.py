"""Exclusive claims on output folders: of two processes, exactly one owns a folder.

A claim is an advisory ``flock`` on a hidden lock file *beside* the folder,
``<parent>/.<name>.lock``, held for as long as the command works on the folder
(beside, not inside, because a one-shot command's folder does not exist until it is
renamed into place). The file names its holder's PID, for the refusal message.

- A folder is claimed by what it is, not by how it was named: the lock goes by the
  folder's real path (symbolic links resolved), so a link to a sweep folder and the
  folder itself are one claim.
- A folder that exists and can be written, inside a parent that cannot (a container's
  volume mount), holds its lock inside, ``<folder>/.pumactl.lock`` (which the
  emptiness checks ignore); the choice depends only on the parent, so every process
  makes the same one.
- A lock file that is not a regular file (a symbolic link, a FIFO) is not ours: it is
  removed as stale, with one line.

- The kernel drops a ``flock`` when its holder dies, however it dies (SIGKILL
  included), so a lock left by a killed process is simply taken over; no PID has to
  be guessed alive or dead.
- A claim is re-entrant within one process (an export claimed by the command line,
  then by :func:`hdl_gen.export.export`): it counts, and the file goes when the count
  reaches zero. :func:`release_all` ends every claim (the command line calls it when
  a command ends).
- Removing a lock file while another process is waiting on it would let a third
  process lock a new file of the same name; so after locking, the holder checks that
  the path still names the file it locked, and starts again if not.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import os
import stat
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from pumactl.io.files import INSIDE_LOCK as INSIDE
from pumactl.spec.errors import PumactlError


class FolderInUse(PumactlError):
    """Another live process holds the folder's claim."""


@dataclass
class _Held:
    fd: int
    count: int
    pid: int  # a forked worker inherits the table; only the holder itself releases


_held: dict[Path, _Held] = {}


def _writable(path: Path) -> bool:
    return os.access(path, os.W_OK | os.X_OK)


def lock_path(folder: Path) -> Path:
    """The lock file of ``folder`` (its real path): ``<parent>/.<name>.lock``, or
    ``<folder>/.pumactl.lock`` when the folder exists and is writable but its parent is
    not."""
    real = Path(os.path.realpath(folder))
    if real.is_dir() and not _writable(real.parent) and _writable(real):
        return real / INSIDE
    return real.parent / f".{real.name}.lock"


def holder(folder: Path) -> int | None:
    """The PID written in ``folder``'s lock file, if one is there and is ours (a
    positive whole number alone on its line)."""
    try:
        path = lock_path(folder)
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
        text = path.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() and int(text) > 0 else None


def _remove_foreign(path: Path) -> None:
    """Remove a lock file that is not a regular file (a link, a FIFO), with one line."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISREG(mode):
        return
    kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a FIFO" if stat.S_ISFIFO(mode)
            else "not a regular file")
    try:
        path.unlink()
    except OSError as err:
        raise PumactlError(f"{path}: the lock file is {kind}, and it cannot be removed "
                           f"({err.strerror}); remove it by hand") from None
    print(f"warning: {path} was {kind}, not a lock file of pumactl's: removed as stale",
          file=sys.stderr, flush=True)


def try_acquire(folder: Path) -> bool:
    """Claim ``folder`` if no other process holds it; ``True`` if this process now does.

    Raises
    ------
    PumactlError
        If the lock file cannot be created (its parent is not writable, say).
    """
    path = lock_path(folder)
    if path in _held and _held[path].pid == os.getpid():
        _held[path].count += 1
        return True
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PumactlError(f"{path.parent}: cannot create the output folder: "
                           f"{err.strerror}") from None
    while True:
        _remove_foreign(path)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
                         | os.O_NONBLOCK, 0o644)
        except OSError as err:
            if err.errno in (errno.ELOOP, errno.ENXIO):  # planted between look and open
                continue
            raise PumactlError(f"{path}: cannot create the folder's lock file: "
                               f"{err.strerror}") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                return False
            raise PumactlError(f"{path}: cannot lock the folder: {err.strerror}") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if not same:  # its holder removed it while we waited: lock the new one
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        _held[path] = _Held(fd, 1, os.getpid())
        return True


def acquire(folder: Path) -> None:
    """Claim ``folder``, or refuse it in one line naming the holder's PID.

    Raises
    ------
    FolderInUse
        Another live process holds the claim.
    """
    pid = None
    # A holder writes its PID just after it locks, and a finished one removes the file:
    # a lock found taken but not yet named (or gone) is asked again, for up to 0.2 s.
    for _ in range(_NAME_TRIES):
        if try_acquire(folder):
            return
        pid = holder(folder)
        if pid:
            break
        time.sleep(_NAME_WAIT)
    who = f"pumactl process {pid}" if pid else \
        f"another process (its lock {lock_path(folder)} names no pumactl process)"
    raise FolderInUse(f"{folder}: in use by {who}; wait for it to end, or choose "
                      "another --out")


_NAME_TRIES, _NAME_WAIT = 20, 0.01


def release(folder: Path) -> None:
    """End one claim of ``folder`` by this process (the last one removes the lock file)."""
    path = lock_path(folder)
    held = _held.get(path)
    if held is None:
        return
    held.count -= 1
    if held.count <= 0:
        _drop(path)


def release_all() -> None:
    """End every claim this process holds."""
    for path in list(_held):
        _drop(path)


def _drop(path: Path) -> None:
    held = _held.pop(path)
    if held.pid != os.getpid():
        return  # a forked child's copy: the lock is its parent's
    # unlink while still locked: a waiter that opened the old file sees it is gone
    try:
        path.unlink()
    except OSError:
        pass
    os.close(held.fd)


atexit.register(release_all)
