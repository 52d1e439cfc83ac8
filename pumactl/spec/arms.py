"""How many joints a scenario's arm has, read before the scenario is built: every
per-joint key is checked against it (:mod:`pumactl.spec.schema`'s ``joints``).

Only the count is read here, from the file's structure (a DH table's links, a URDF's
moving joints), less the locked ones; the arm itself is built and checked by
:mod:`pumactl.plant` (a URDF that is not a chain is refused there, in one line).
"""

from __future__ import annotations

import functools
import xml.parsers.expat
from pathlib import Path

from pumactl.spec.errors import ConfigError

PAPER_JOINTS = 3  # the paper's arm: PUMA 560 joints 1 to 3, the AKB model
# the shipped arms: pumactl/plant/arms/<name>.yaml (found by path: spec imports no plant)
SHIPPED = Path(__file__).resolve().parents[1] / "plant" / "arms"


def resolve(arm: str, base: Path | None) -> str:
    """A shipped arm's name as it is; a file path made absolute against ``base`` (the
    scenario's folder), so that the resolved scenario reads from anywhere."""
    if "/" not in arm and (SHIPPED / f"{arm}.yaml").is_file():
        return arm
    path = Path(arm).expanduser()
    if not path.is_absolute() and base is not None:
        path = base / path
    return str(path.resolve())


def resolve_in(data, folder: Path | None) -> bool:
    """Make plain scenario data's ``plant.arm`` absolute against ``folder`` (its file's
    folder), in place; whether the data names an arm."""
    plant = data.get("plant") if isinstance(data, dict) else None
    if not (isinstance(plant, dict) and isinstance(plant.get("arm"), str)):
        return False
    plant["arm"] = resolve(plant["arm"], folder)
    return True


def file_of(arm: str) -> Path:
    """The file of an arm (a shipped name or a path)."""
    shipped = SHIPPED / f"{arm}.yaml"
    return shipped if "/" not in arm and shipped.is_file() else Path(arm)


def joint_count(arm: str, locked, source: str) -> int:
    """The moving joints of ``arm`` less ``locked``. A file's joints are read once while
    it is unchanged (a sweep builds every run's scenario against the same arm).

    Raises
    ------
    ConfigError
        The file cannot be read, or is neither a URDF nor a DH table.
    """
    path = file_of(arm)
    try:
        stat = path.stat()
        names = _joint_names(str(path), (stat.st_mtime_ns, stat.st_size))
    except (OSError, UnicodeDecodeError) as err:
        names = ", ".join(sorted(p.stem for p in SHIPPED.glob("*.yaml")))
        raise ConfigError(source, "plant.arm", f"{arm!r} is neither a shipped arm ({names}) "
                          f"nor a readable file ({getattr(err, 'strerror', None) or err})"
                          ) from None
    except _NotAnArm as err:
        raise ConfigError(source, "plant.arm", str(err)) from None
    locked = set(locked or ())
    unknown = locked - set(names)
    if unknown:
        raise ConfigError(source, "plant.locked", f"no joint named {sorted(unknown)[0]!r} in "
                          f"{path.name} (its joints: {', '.join(names)})")
    count = len([n for n in names if n not in locked])
    if count < 1:
        raise ConfigError(source, "plant.locked", "every joint is locked")
    return count


class _NotAnArm(ValueError):
    """A readable file that is no URDF or DH table (the message names it)."""


@functools.lru_cache(maxsize=32)
def _joint_names(path: str, stamp: tuple[int, int]) -> tuple[str, ...]:
    """The names of the moving joints of the arm file ``path`` as it is at ``stamp``
    (mtime, size)."""
    file = Path(path)
    if file.suffix.lower() == ".urdf":
        return tuple(_urdf_moving_joints(file.read_text(encoding="utf-8"), file))
    if file.suffix.lower() in (".yaml", ".yml"):
        from pumactl.spec.yamlio import read_yaml

        table = read_yaml(file)
        links = table.get("links") if isinstance(table, dict) else None
        if not isinstance(links, list):
            raise _NotAnArm(f"{file}: not a DH table (no links list)")
        return tuple(str(link.get("name", f"joint{i + 1}")) if isinstance(link, dict)
                     else f"joint{i + 1}" for i, link in enumerate(links))
    raise _NotAnArm(f"{file}: not a .urdf or a .yaml DH table")


def _urdf_moving_joints(text: str, path: Path) -> list[str]:
    names: list[str] = []

    def start(tag, attrib):
        if tag == "joint" and attrib.get("type") not in (None, "fixed"):
            names.append(attrib.get("name", f"joint{len(names) + 1}"))

    def refuse_entities(*_args):
        raise _NotAnArm(f"{path}: entity declarations are not read")

    parser = xml.parsers.expat.ParserCreate()
    parser.StartElementHandler = start
    parser.EntityDeclHandler = refuse_entities
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as err:
        raise _NotAnArm(f"{path}: line {err.lineno}: not XML") from None
    return names
