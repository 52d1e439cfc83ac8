"""How many joints a scenario's arm has, read before the scenario is built: every
per-joint key is checked against it (:mod:`pumactl.spec.schema`'s ``joints``).

Only the count is read here, from the file's structure (a DH table's links, a URDF's
moving joints), less the locked ones; the arm itself is built and checked by
:mod:`pumactl.plant` (a URDF that is not a chain is refused there, in one line).
"""

from __future__ import annotations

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


def file_of(arm: str) -> Path:
    """The file of an arm (a shipped name or a path)."""
    shipped = SHIPPED / f"{arm}.yaml"
    return shipped if "/" not in arm and shipped.is_file() else Path(arm)


def joint_count(arm: str, locked, source: str) -> int:
    """The moving joints of ``arm`` less ``locked``.

    Raises
    ------
    ConfigError
        The file cannot be read, or is neither a URDF nor a DH table.
    """
    path = file_of(arm)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        names = ", ".join(sorted(p.stem for p in SHIPPED.glob("*.yaml")))
        raise ConfigError(source, "plant.arm", f"{arm!r} is neither a shipped arm ({names}) "
                          f"nor a readable file ({getattr(err, 'strerror', None) or err})"
                          ) from None
    locked = set(locked or ())
    if path.suffix.lower() == ".urdf":
        names = _urdf_moving_joints(text, path, source)
    elif path.suffix.lower() in (".yaml", ".yml"):
        from pumactl.spec.yamlio import read_yaml

        table = read_yaml(path)
        links = table.get("links") if isinstance(table, dict) else None
        if not isinstance(links, list):
            raise ConfigError(source, "plant.arm", f"{path}: not a DH table (no links list)")
        names = [str(link.get("name", f"joint{i + 1}")) if isinstance(link, dict)
                 else f"joint{i + 1}" for i, link in enumerate(links)]
    else:
        raise ConfigError(source, "plant.arm", f"{path}: not a .urdf or a .yaml DH table")
    unknown = locked - set(names)
    if unknown:
        raise ConfigError(source, "plant.locked", f"no joint named {sorted(unknown)[0]!r} in "
                          f"{path.name} (its joints: {', '.join(names)})")
    count = len([n for n in names if n not in locked])
    if count < 1:
        raise ConfigError(source, "plant.locked", "every joint is locked")
    return count


def _urdf_moving_joints(text: str, path: Path, source: str) -> list[str]:
    names: list[str] = []

    def start(tag, attrib):
        if tag == "joint" and attrib.get("type") not in (None, "fixed"):
            names.append(attrib.get("name", f"joint{len(names) + 1}"))

    parser = xml.parsers.expat.ParserCreate()
    parser.StartElementHandler = start
    parser.EntityDeclHandler = lambda *_a: (_ for _ in ()).throw(
        ConfigError(source, "plant.arm", f"{path}: entity declarations are not read"))
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as err:
        raise ConfigError(source, "plant.arm", f"{path}: line {err.lineno}: not XML") from None
    return names
