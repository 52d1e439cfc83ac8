"""``pumactl configs copy DIR``: the shipped configs copied out for editing, all or nothing.

The copy is assembled in a hidden staging folder beside ``DIR`` and renamed into
place only when every file is there, so a full disk or an interrupt leaves no
partial set; a folder inside the installed package (or the checkout's
``configs/``) is refused, since the copies would then be listed as shipped configs.
"""

from __future__ import annotations

import os
from pathlib import Path

import pumactl
from pumactl.io import files, jobs
from pumactl.spec import PumactlError, shipped


def _inside(path: Path, folder: Path) -> bool:
    try:
        Path(os.path.realpath(path)).relative_to(os.path.realpath(folder))
    except ValueError:
        return False
    return True


def copy_shipped(dest: Path) -> list[str]:
    """Copy every shipped config into the new (or empty) folder ``dest``, keeping the
    subfolders (sweeps find their bases); return the names copied.

    Raises
    ------
    PumactlError
        ``dest`` is inside the package or the shipped configs, holds something, or is
        being written by another process; or a file cannot be written (named, and
        nothing is left behind).
    """
    root, names = shipped.root(), shipped.names()
    for package in (root, Path(pumactl.__file__).parent):
        if _inside(dest, package):
            raise PumactlError(f"{dest}: is inside the installed package ({package}); "
                               "copy the configs to a folder of your own")
    with jobs.claimed(dest, hint="choose a new folder"), files.staged_folder(dest) as tmp:
        for name in names:
            try:
                files.copy_files(root, [name], tmp)
            except OSError as err:
                raise PumactlError(f"{dest}: cannot copy {name}: {err.strerror or err}; "
                                   "nothing was written") from None
    return names
