"""The configs pumactl ships: found inside the installed package, from any folder.

In a checkout they are the top-level ``configs/`` folder (one copy in git); the
build packages that folder as ``pumactl.configs`` (see ``pyproject.toml``), so a
plain ``pip install .`` has them too. ``pumactl configs`` lists them and
``pumactl configs copy DIR`` copies them out for editing.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

PACKAGE = "pumactl.configs"


def root() -> Path:
    """The folder of the shipped configs (the checkout's ``configs/`` when editable)."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"{PACKAGE} is not installed with pumactl; reinstall it "
                                "(pip install .)")
    return Path(next(iter(spec.submodule_search_locations)))


def path(name: str) -> Path:
    """The shipped config ``name``, e.g. ``"fpga.yaml"`` or ``"paper/table3.yaml"``."""
    return root() / name


def names() -> list[str]:
    """Every shipped config, relative to :func:`root`, sorted (``paper/fig5.yaml``, ...)."""
    base = root()
    return sorted(p.relative_to(base).as_posix() for p in base.rglob("*.yaml"))


def resolve(config: str | Path) -> Path:
    """``config`` as given when that file exists, else the shipped config of that name
    (so ``configs/fpga.yaml`` works from a checkout and from anywhere after an install)."""
    given = Path(config)
    if given.exists():
        return given
    text = given.as_posix()
    for prefix in ("configs/", "./configs/"):
        if text.startswith(prefix):
            text = text[len(prefix):]
    candidate = path(text)
    return candidate if candidate.is_file() else given
