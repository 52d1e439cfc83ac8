"""A stage's record: what one export stage read, ran and wrote, as a small JSON file.

Every stage of an export (:mod:`hdl_gen.flow.stages`) leaves ``stages/<stage>.json`` in
the export folder::

    {"stage": "route", "ran": true, "reason": "", "failed": false, "seconds": 41.2,
     "tools": {"yosys": "Yosys 0.47 ...", "nextpnr-ecp5": "nextpnr-0.7 ..."},
     "commands": [{"tool": ..., "version": ..., "command": ..., "returncode": 0,
                   "seconds": ...}, ...],
     "inputs": {"pumactl_controller.v": "<sha256>"},
     "outputs": {"route-ecp5-85k-seed1.json": "<sha256>", ...},
     "result": {...}}

``result`` is the stage's section of the report, which renders records and runs
nothing. ``inputs`` are the files the stage read, hashed when it ran: a record whose
input has changed since (its design converted again, say) is *stale*, and the report
says which and how to bring it up to date. The manifest's ``flow`` section lists the
stages that ran, each with its tools' versions and commands.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from pumactl.io import files

FOLDER = "stages"   # the records' folder inside an export folder
# every stage, in the order an export runs them (hdl_gen.flow.stages holds their bodies)
STAGE_ORDER = ("convert", "vectors", "simulate", "synthesise", "prove", "route", "gatelevel",
               "estimate", "smc-only", "bitstream")
MANIFEST = "manifest.json"


def digest(path: Path) -> str:
    """The sha256 of one file's bytes, in hex."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def hashed(folder: Path, patterns: tuple[str, ...]) -> dict[str, str]:
    """``{relative path: sha256}`` of the files under ``folder`` matching ``patterns``
    (globs, relative to the folder), sorted by path; a pattern matching nothing adds
    nothing."""
    found: dict[str, str] = {}
    for pattern in patterns:
        for path in sorted(folder.glob(pattern)):
            if path.is_file():
                found[path.relative_to(folder).as_posix()] = digest(path)
    return dict(sorted(found.items()))


@dataclass
class Record:
    """One stage's record (the module docstring shows its file)."""

    stage: str
    ran: bool
    result: dict | None
    reason: str = ""
    failed: bool = False
    seconds: float = 0.0
    commands: list[dict] = field(default_factory=list)
    inputs: dict[str, str] = field(default_factory=dict)
    outputs: dict[str, str] = field(default_factory=dict)

    @property
    def tools(self) -> dict[str, str]:
        """Each tool the stage ran, with the version it reported."""
        return {c["tool"]: c["version"] for c in self.commands}

    def as_dict(self) -> dict:
        return {"stage": self.stage, "ran": self.ran, "reason": self.reason,
                "failed": self.failed, "seconds": round(self.seconds, 3),
                "tools": self.tools, "commands": self.commands, "inputs": self.inputs,
                "outputs": self.outputs, "result": self.result}

    def ledger_entry(self) -> dict:
        """The stage's line in the manifest's ``flow`` section."""
        return {"ran": self.ran, "reason": self.reason, "failed": self.failed,
                "tools": self.tools, "commands": [c["command"] for c in self.commands],
                "record": f"{FOLDER}/{self.stage}.json"}

    def stale_inputs(self, folder: Path) -> list[str]:
        """The inputs that changed (or went) since the stage ran."""
        changed = []
        for name, sha in self.inputs.items():
            path = folder / name
            if not path.is_file() or digest(path) != sha:
                changed.append(name)
        return changed


def path_of(folder: Path, stage: str) -> Path:
    return Path(folder) / FOLDER / f"{stage}.json"


def write(folder: Path, record: Record) -> None:
    """Write the record (atomically) and enter it in the manifest's ``flow`` section
    when the folder has a manifest (the export's first stages run before it is
    written; the export enters them itself)."""
    folder = Path(folder)
    (folder / FOLDER).mkdir(exist_ok=True)
    files.write_text(path_of(folder, record.stage), json.dumps(record.as_dict(), indent=2)
                     + "\n")
    manifest = folder / MANIFEST
    if manifest.is_file():
        data = json.loads(manifest.read_text(encoding="utf-8"))
        data.setdefault("flow", {})[record.stage] = record.ledger_entry()
        files.write_text(manifest, json.dumps(data, indent=2) + "\n")


def read(folder: Path, stage: str) -> Record | None:
    """The stage's record in ``folder``, or None when the stage has not run there.

    Raises
    ------
    ValueError
        The record is there but is not a record (the message names the file).
    """
    path = path_of(folder, stage)
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        return Record(stage=d["stage"], ran=bool(d["ran"]), result=d["result"],
                      reason=d.get("reason", ""), failed=bool(d.get("failed", False)),
                      seconds=float(d.get("seconds", 0.0)),
                      commands=list(d.get("commands", [])), inputs=dict(d.get("inputs", {})),
                      outputs=dict(d.get("outputs", {})))
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: not a stage record ({err})") from None


def ledger(folder: Path, stages: tuple[str, ...]) -> dict:
    """The manifest's ``flow`` section from the records of ``stages`` that are there."""
    out = {}
    for stage in stages:
        rec = read(folder, stage)
        if rec is not None:
            out[stage] = rec.ledger_entry()
    return out
