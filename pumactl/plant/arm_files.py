"""An arm named on the command line: a URDF file, a DH table in YAML, or a shipped arm;
and its one-screen summary (what ``pumactl arm`` prints)."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from pumactl.plant.chain import Chain
from pumactl.plant.dh import from_dh
from pumactl.plant.urdf import from_urdf
from pumactl.spec.errors import PumactlError

SHIPPED_DIR = Path(__file__).parent / "arms"


def load(name_or_path: str | Path, *, consistency: str = "strict", locked=()) -> Chain:
    """The chain of ``name_or_path``: a shipped arm's name (``puma560_6dof``, ``ur5``), a
    ``.urdf`` file, or a DH table (``.yaml``). A URDF's ``consistency`` is the caller's;
    a DH table says its own. ``locked``: joint names (held at 0) or a mapping of name to
    position.

    A file is read once while it is unchanged (its mtime and size): a sweep builds many
    runs' plants from one arm. The chain returned is shared: read it, do not change it.

    Raises
    ------
    PumactlError
        One line naming the file, the element or key, and the problem.
    """
    shipped = SHIPPED_DIR / f"{name_or_path}.yaml"
    path = shipped if "/" not in str(name_or_path) and shipped.is_file() else Path(name_or_path)
    if not path.is_file():
        names = ", ".join(sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml")))
        raise PumactlError(f"{path}: no such file, nor a shipped arm ({names})")
    if path.suffix.lower() not in (".urdf", ".yaml", ".yml"):
        raise PumactlError(f"{path}: not a .urdf or a .yaml DH table")
    held = dict(locked) if isinstance(locked, dict) else dict.fromkeys(locked, 0.0)
    stat = path.stat()
    return _load(str(path), (stat.st_mtime_ns, stat.st_size), consistency,
                 tuple(sorted(held.items())))


@functools.lru_cache(maxsize=32)
def _load(path: str, stamp: tuple[int, int], consistency: str,
          locked: tuple[tuple[str, float], ...]) -> Chain:
    """:func:`load`'s reading of ``path`` as it is at ``stamp`` (mtime, size)."""
    if path.lower().endswith(".urdf"):
        return from_urdf(path, consistency=consistency, locked=dict(locked))
    return from_dh(Path(path), locked=dict(locked))


def summary(chain: Chain) -> list[str]:
    """The arm in lines: its joints (kind, limits, the mass each moves), M at q = 0 and
    at the middle of the limits (positive definite, condition number), gravity at 0."""
    masses = [j.body.mass for j in chain.joints]
    lines = [f"{chain.name}: {chain.n} moving joints, {sum(masses):.3f} kg moved",
             "joint        kind       limits               body mass (kg)  armature"]
    for j, arm in zip(chain.joints, chain.friction.armature, strict=True):
        lo, hi = j.limits
        lim = "none" if not np.isfinite(lo) and not np.isfinite(hi) else f"{lo:.3f} .. {hi:.3f}"
        lines.append(f"{j.name:<12} {j.kind:<10} {lim:<20} {j.body.mass:<15.4g} {arm:.4g}")
    for label, q in (("q = 0", np.zeros(chain.n)), ("mid-limits", _middle(chain))):
        eig = np.linalg.eigvalsh(chain.inertia(q))
        verdict = "positive definite" if eig[0] > 0 else "NOT positive definite"
        lines.append(f"M at {label}: {verdict}, eigenvalues {eig[0]:.4g} .. "
                     f"{eig[-1]:.4g} kg m^2 (condition {eig[-1] / abs(eig[0]):.3g})")
    lines.append("gravity at q = 0 (N m): "
                 + ", ".join(f"{g:.4g}" for g in chain.gravity(np.zeros(chain.n))))
    return lines


def _middle(chain: Chain) -> np.ndarray:
    return np.array([0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi) else 0.0
                     for lo, hi in (j.limits for j in chain.joints)])
