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
    """``config`` as given when that file exists; else, for a relative ``configs/NAME``
    that names a shipped config, that shipped file. So ``pumactl run
    configs/step_noise.yaml`` works in a checkout and from any folder after an install,
    and a path without the ``configs/`` prefix is never silently replaced."""
    given = Path(config)
    if given.exists() or given.is_absolute():
        return given
    parts = given.parts[1:] if given.parts[:1] == (".",) else given.parts
    if len(parts) < 2 or parts[0] != "configs":
        return given
    candidate = path("/".join(parts[1:]))
    return candidate if candidate.is_file() else given
