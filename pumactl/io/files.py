"""The one output-folder policy and the one atomic-write helper every command uses.

- A folder name built from user input (a scenario or sweep name) goes through
  :func:`safe_name`.
- A command's output folder is claimed through :mod:`pumactl.io.jobs`: an existing
  folder with content is refused, never deleted or overwritten.
- Files are written with :func:`write_text` / :func:`write_with`: to a hidden
  temporary name beside the target, then renamed, so a reader sees the old file
  or the whole new one, never a part.
- A folder assembled in one go (a run, an export) is built by :func:`staged_folder`
  under a hidden temporary name and renamed into place when complete; on any
  error the temporary folder is removed.
"""

from __future__ import annotations

import datetime as _dt
import os
import re
import shutil
import stat
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pumactl.spec.errors import PumactlError


def remove_paths(folder: Path, names: tuple[str, ...]) -> None:
    """Remove ``folder/name`` for each of ``names``, a file or a whole folder, if there."""
    for name in names:
        path = folder / name
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)


def utc_stamp() -> str:
    """The time stamp of output folder names, e.g. 20261213T221500Z."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")


# A folder name stays well under the 255 bytes of common file systems, with room for
# the time stamp and a -N suffix.
MAX_NAME = 100


def safe_name(name: str) -> str:
    """``name`` reduced to letters, digits, ``_ . -`` (no separator, no leading dot, so
    it can never leave the folder it is joined to), at most :data:`MAX_NAME` characters."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._")[:MAX_NAME].rstrip("._") or "run"


INSIDE_LOCK = ".pumactl.lock"  # pumactl.io.lock.INSIDE: a claim, not content


def is_empty_or_missing(folder: Path) -> bool:
    """Whether ``folder`` is absent or holds nothing but pumactl's own claim on it."""
    return not folder.exists() or (folder.is_dir() and all(
        p.name == INSIDE_LOCK for p in folder.iterdir()))


def read_regular_text(path: Path) -> str:
    """The UTF-8 text of ``path``, read only if it is a regular file: a FIFO planted in a
    folder being resumed would block the read forever, a device might never end.

    Raises
    ------
    PumactlError
        ``path`` is not a regular file.
    OSError, UnicodeDecodeError
        It cannot be opened or is not UTF-8.
    """
    # O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise PumactlError(f"{path}: is not a regular file (a FIFO, device or folder); "
                               "nothing was read from it")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read()
    finally:
        os.close(fd)
    return data.decode("utf-8")


def prepare_root(root: Path) -> None:
    """Create the output root (before a long simulation, so a bad path fails at once)."""
    if root.is_symlink() and not root.exists():
        raise PumactlError(f"{root}: is a dangling symbolic link (to {os.readlink(root)}); "
                           "choose another --out")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PumactlError(f"{root}: cannot create the output folder: {err.strerror}") from None
    if not os.access(root, os.W_OK):
        raise PumactlError(f"{root}: the output folder is not writable")


def _tmp_beside(path: Path) -> Path:
    return path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")


def write_with(path: Path, write: Callable[[Path], None]) -> None:
    """Let ``write(tmp)`` create a file at a temporary name beside ``path``, then rename it
    to ``path``; if ``write`` fails, the temporary file is removed."""
    tmp = _tmp_beside(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


STAGE_PREFIX = ".tmp-"
STAGE_LOCK = ".stage.lock"  # held while a staging folder is written; gone when it is done


def _stage_lock(folder: Path) -> int:
    """Create and hold (``flock``) the staging lock inside ``folder``; return its fd."""
    import fcntl

    fd = os.open(folder / STAGE_LOCK, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC,
                 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return fd


def remove_abandoned_stages(parent: Path) -> list[Path]:
    """Remove the staging folders in ``parent`` that a killed process left (their stage
    lock is free), each with one line; return them. A stage another process is writing
    is left alone (its lock is held)."""
    import fcntl
    import sys

    removed = []
    try:
        entries = [p for p in parent.iterdir() if p.name.startswith(STAGE_PREFIX)
                   and p.is_dir() and not p.is_symlink()]
    except OSError:
        return removed
    for stage in entries:
        try:
            fd = os.open(stage / STAGE_LOCK, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            continue  # no stage lock: not one of ours, or just being made
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue  # a live process is writing it
        try:
            shutil.rmtree(stage, ignore_errors=True)
        finally:
            os.close(fd)
        if not stage.exists():
            removed.append(stage)
            print(f"warning: removed {stage}, a half-written output folder that a killed "
                  "process left", file=sys.stderr, flush=True)
    return removed


@contextmanager
def staged_folder(final: Path, expect: tuple[str, ...] = ()) -> Iterator[Path]:
    """Assemble a folder at a hidden temporary name beside ``final``; rename it to
    ``final`` when the block ends without error and every file of ``expect`` is there
    (checked, so that a folder deleted mid-write, then partly recreated by a later
    write, is never presented as complete); else remove it.

    ``final`` must not exist yet and should be claimed by this process (see
    :func:`pumactl.io.jobs.claim`, :func:`~pumactl.io.jobs.claim_new`); an empty folder
    there is replaced. When ``final`` is an empty folder whose parent cannot be written
    (a container's volume mount), the stage is made inside it and its files are moved
    up one by one at the end, ``expect``'s last.

    A staging folder holds a lock while it is written; one that a killed process left
    (SIGKILL gives no chance to clean up) is removed by the next command that stages
    beside it, with one line.

    Raises
    ------
    PumactlError
        If an expected file is missing when the block ends (the folder changed under us).
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    inside = final.is_dir() and not os.access(final.parent, os.W_OK | os.X_OK)
    # absolute, so that tools run inside it (GHDL, Yosys) see the same path as we do
    home = final.resolve() if inside else final.parent.resolve()
    remove_abandoned_stages(home)
    tmp = home / f"{STAGE_PREFIX}{final.name}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    fd = _stage_lock(tmp)
    try:
        yield tmp
        missing = [name for name in expect if not (tmp / name).is_file()]
        if missing:
            raise PumactlError(f"{final}: the output folder changed while it was written "
                               f"({', '.join(missing)} missing); nothing was kept")
        (tmp / STAGE_LOCK).unlink()
        _fsync_tree(tmp)
        if inside:
            names = sorted(p.name for p in tmp.iterdir())
            for name in [n for n in names if n not in expect] + [n for n in expect
                                                                if n in names]:
                os.rename(tmp / name, final / name)
            tmp.rmdir()
        else:
            if final.is_dir() and is_empty_or_missing(final):
                (final / INSIDE_LOCK).unlink(missing_ok=True)
                final.rmdir()  # an empty --out folder the user made for us
            os.rename(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """Flush a finished folder's files to disk before it is renamed into place, so that
    a crash after the rename cannot leave a complete-looking folder of empty files."""
    for path in folder.rglob("*"):
        if path.is_file():
            with path.open("rb") as fh:
                os.fsync(fh.fileno())


def copy_files(src: Path, names: list[str], dest: Path) -> list[Path]:
    """Copy ``src/name`` for every relative ``name`` into ``dest`` (made, with its
    subfolders), each file atomically; return the copies."""
    copied = []
    for name in names:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        data = (src / name).read_bytes()
        write_with(target, lambda tmp, data=data: tmp.write_bytes(data))
        copied.append(target)
    return copied


def save_figure(fig, path: Path, dpi: int = 100) -> None:
    """A matplotlib figure as PNG at ``path``, atomically (never a 0-byte file)."""
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
