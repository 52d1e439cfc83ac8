"""Job folders: the one way a command claims, stamps, resumes and cleans up its output folder.

A *job* is one command's output folder: a sweep, a search (``tune``), a
reproduction, an FPGA export, explore or range analysis. Every command goes
through this module:

- :func:`default_folder` names a new folder ``root/<kind>/<UTC time>[-name]``;
- :func:`claim` refuses a folder that holds anything (nothing of a user's is ever
  deleted or overwritten);
- every folder a command works on is *claimed* for the command's life
  (:mod:`pumactl.io.lock`): a second process is refused in one line naming the
  first one's PID, and a same-second default name moves on to the next free suffix;
- a resumable job (sweep, tune) is opened with :func:`open_job`: a new one writes
  its resolved spec with the plan hash on the first line (the *plan stamp*);
  ``resume`` checks that stamp, so a folder is only ever continued by the plan
  that made it;
- :meth:`Job.abandon` removes what a new job made when it ends with nothing worth
  keeping, and never the folder itself if it existed before.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from pumactl.io import lock
from pumactl.io.files import (
    is_empty_or_missing,
    read_regular_text,
    remove_paths,
    safe_name,
    utc_stamp,
    write_text,
)
from pumactl.spec.errors import PumactlError

PLAN_HASH = "# plan_hash: "  # the first line of a resumable folder's resolved spec


def default_folder(root: Path, kind: str, name: str = "") -> Path:
    """``root/kind/<UTC time>[-name]``, with ``-2``, ``-3`` ... when that exists or another
    process has claimed it; the folder returned is claimed by this process."""
    base = utc_stamp() + (f"-{safe_name(name)}" if name else "")
    return claim_new(root / kind, base)


def claim_new(parent: Path, base: str) -> Path:
    """``parent/base``, or ``parent/base-2``, ``-3`` ...: the first that neither exists
    nor is claimed by another process, claimed for this one."""
    i = 1
    while True:
        candidate = parent / (base if i == 1 else f"{base}-{i}")
        i += 1
        if candidate.exists() or candidate.is_symlink() or not lock.try_acquire(candidate):
            continue
        if candidate.exists():  # its maker finished between our two looks
            lock.release(candidate)
            continue
        return candidate


def _check_free(folder: Path, hint: str) -> None:
    if folder.is_symlink() and not folder.exists():
        raise PumactlError(f"{folder}: is a dangling symbolic link (to "
                           f"{os.readlink(folder)}); choose another --out")
    if folder.exists() and not folder.is_dir():
        raise PumactlError(f"{folder}: exists and is not a folder; {hint}")
    if not is_empty_or_missing(folder):
        raise PumactlError(f"{folder}: the folder exists and is not empty; {hint}")


def claim(folder: Path, *, hint: str = "choose another --out") -> Path:
    """Claim ``folder`` for this process (:mod:`pumactl.io.lock`) and refuse it if it
    holds anything; nothing of a user's is ever deleted.

    Raises
    ------
    PumactlError
        If the folder exists and is not empty, or is not a folder, or is a dangling
        link; :class:`~pumactl.io.lock.FolderInUse` if another process holds it.
    """
    _check_free(folder, hint)  # the common refusal, before any lock file is made
    lock.acquire(folder)
    try:
        _check_free(folder, hint)  # again, now that no other process can change it
    except PumactlError:
        lock.release(folder)
        raise
    return folder


def release(folder: Path) -> None:
    """End this process's claim of ``folder`` (taken by :func:`claim` and friends)."""
    lock.release(folder)


@contextmanager
def claimed(folder: Path, *, hint: str = "choose another --out") -> Iterator[Path]:
    """:func:`claim` ``folder`` for the block, then :func:`release` it."""
    claim(folder, hint=hint)
    try:
        yield folder
    finally:
        release(folder)


def output_folder(out: Path | None, kind: str, name: str = "",
                  root: Path = Path("results")) -> Path:
    """A one-shot job's folder: ``out`` (claimed), or a new :func:`default_folder`."""
    return claim(out) if out is not None else default_folder(root, kind, name)


@dataclass(frozen=True)
class Kind:
    """What kind of resumable job a folder holds.

    Attributes
    ----------
    name : str
        The folder kind in messages (``"sweep"``, ``"tune"``).
    results : str
        Its subfolder of ``results/`` (``"sweeps"``, ``"tune"``).
    work : str
        The work in messages (``"sweep"``, ``"search"``).
    resolved : str
        The resolved spec's file name, whose first line is the plan stamp.
    changed : str
        What a different plan hash means, for the refusal.
    made : tuple of str
        What a new job of this kind creates besides the resolved spec (removed by
        :meth:`Job.abandon`).
    """

    name: str
    results: str
    work: str
    resolved: str
    changed: str
    made: tuple[str, ...] = ()

    def default_folder(self, root: Path, name: str) -> Path:
        """A new folder of this kind, ``root/<results>/<UTC time>-<name>``."""
        return default_folder(root, self.results, name)


@dataclass(frozen=True)
class Job:
    """An open resumable job folder.

    Attributes
    ----------
    folder : Path
    kind : Kind
    resumed : bool
        Opened with ``resume`` (the folder held this plan's earlier work).
    existed : bool
        The folder existed (empty) before a new job claimed it: :meth:`abandon`
        then leaves it in place.
    """

    folder: Path
    kind: Kind
    resumed: bool
    existed: bool

    def release(self) -> None:
        """End this process's claim of the folder (the job is over)."""
        lock.release(self.folder)

    def abandon(self) -> None:
        """Remove what a new job made, when it ends with nothing worth keeping (the claim
        is kept until :meth:`release`, so nobody else starts in a folder being emptied)."""
        if self.resumed:
            return
        remove_paths(self.folder, (self.kind.resolved, *self.kind.made))
        if not self.existed:
            try:
                self.folder.rmdir()
            except OSError:
                pass  # something else is in it now: not ours to remove


def open_job(folder: Path, kind: Kind, digest: str, resolved_text: str, *,
             resume: bool) -> Job:
    """Create a new job folder, or reopen one with ``resume``.

    A new folder must be missing or empty; it gets ``kind.resolved``, the plan hash
    ``digest`` on its first line and ``resolved_text`` after it. With ``resume`` the
    folder must carry that very hash.

    Raises
    ------
    PumactlError
        A folder with content without ``resume``; with it, a missing folder, one that
        is not of this kind, or one of another plan. An OS error creating it.
    """
    if resume:
        check_stamp(folder, kind, digest)  # refuse a foreign folder before locking
        lock.acquire(folder)  # a second resumer is refused, naming the first one's PID
        try:
            check_stamp(folder, kind, digest)
        except PumactlError:
            lock.release(folder)
            raise
        return Job(folder, kind, resumed=True, existed=True)
    claim(folder, hint=f"use --resume to continue that {kind.work}, or another --out")
    existed = folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_text(folder / kind.resolved, f"{PLAN_HASH}{digest}\n" + resolved_text)
    except OSError as err:
        lock.release(folder)
        raise PumactlError(f"{folder}: cannot create the {kind.work} folder: "
                           f"{err.strerror}") from None
    return Job(folder, kind, resumed=False, existed=existed)


def check_stamp(folder: Path, kind: Kind, digest: str) -> None:
    """Refuse to resume into ``folder`` unless its resolved spec carries plan hash ``digest``.

    Raises
    ------
    PumactlError
        A missing folder, a folder that is not one of ours, or one of another plan.
    """
    if not folder.is_dir():
        raise PumactlError(f"{folder}: no {kind.work} to resume there")
    try:
        first = read_regular_text(folder / kind.resolved).partition("\n")[0]
    except (OSError, UnicodeDecodeError):
        first = ""
    if not first.startswith(PLAN_HASH):
        raise PumactlError(f"{folder}: not a pumactl {kind.name} folder (no {kind.resolved} "
                           "with a plan hash); nothing there was touched")
    if first[len(PLAN_HASH):].strip() != digest:
        raise PumactlError(f"{folder}: holds a different {kind.work} ({kind.changed} changed "
                           "since); resume it with the spec it ran, or use a new --out")
