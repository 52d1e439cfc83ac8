"""What a stage's body is given: its folder, the progress callback, the options, and
readers for what the stages before it left in the folder."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from hdl_gen.flow.stages import record


@dataclass
class Context:
    """A stage's view of the export folder."""

    folder: Path
    progress: object
    options: dict

    def option(self, name: str, default=None):
        return self.options.get(name, default)

    def earlier(self, stage: str) -> dict | None:
        """The result of an earlier stage's record in the folder, or None."""
        rec = record.read(self.folder, stage)
        return None if rec is None else rec.result

    def section(self, stage: str, missing: str) -> dict:
        """An earlier stage's result as a report section: ``{"ran": False, "reason":
        missing}`` when that stage has not run, or did not apply."""
        result = self.earlier(stage)
        return result if result is not None else {"ran": False, "reason": missing}

    @functools.cached_property
    def manifest(self) -> dict:
        from hdl_gen.flow.report import read_manifest

        return read_manifest(self.folder)

    @functools.cached_property
    def scenario(self):
        """The scenario of the export: the one given (the export's first stages), else
        the folder's ``config.resolved.yaml``."""
        given = self.options.get("scenario")
        if given is not None:
            return given
        from pumactl import spec

        return spec.load(self.folder / "config.resolved.yaml")

    @functools.cached_property
    def design(self):
        """The export's :class:`~hdl_gen.rtl.convert.Design`: the one given (the export
        builds it once), else the scenario's."""
        given = self.options.get("design")
        if given is not None:
            return given
        from hdl_gen.rtl.convert import Design

        return Design.from_scenario(self.scenario, self.source)

    @property
    def source(self) -> str:
        return self.options.get("source") or self.manifest_source()

    def manifest_source(self) -> str:
        path = self.folder / record.MANIFEST
        return self.manifest.get("source", "<scenario>") if path.is_file() else "<scenario>"
