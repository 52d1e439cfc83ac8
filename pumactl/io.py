"""Run folders: resolved config, run record, time series, metrics and figures.

A run folder is assembled under a hidden temporary name in the output root and
renamed into place only when complete, so an interrupted or failed write
leaves no half-written run behind.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

import pumactl
from pumactl.config import TIMESERIES_SIGNALS, resolved_dict
from pumactl.errors import PumactlError
from pumactl.runner import RunOutcome


def timeseries_header(extras: tuple[str, ...] = ()) -> list[str]:
    """Column names: t, the fixed signals per joint, then the controller's own signals."""
    names = TIMESERIES_SIGNALS + tuple(extras)
    return ["t"] + [f"{name}{j}" for name in names for j in (1, 2, 3)]


def timeseries_table(outcome: RunOutcome, run: int = 0) -> np.ndarray:
    """The time series of run ``run`` as a (T, 22 + 3 x extras) array, columns per
    :func:`timeseries_header` with the result's extras."""
    r = outcome.result
    q_d = r.q_d if r.q_d.ndim == 2 else r.q_d[:, run]
    q = r.q[:, run]
    return np.column_stack([r.t, q_d, q, r.qd[:, run], q - q_d, r.s[:, run], r.tau[:, run],
                            r.disturbance[:, run], *(x[:, run] for x in r.extras.values())])


def write_timeseries(path: Path, table: np.ndarray, extras: tuple[str, ...] = ()) -> None:
    # A fixed format with 12 significant digits: the same config and seed give
    # a byte-identical file.
    np.savetxt(path, table, fmt="%.12g", delimiter=",",
               header=",".join(timeseries_header(extras)), comments="")


def git_sha() -> str | None:
    """The commit of the pumactl source tree, if it is a git checkout."""
    here = Path(pumactl.__file__).resolve().parent
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def versions() -> dict[str, str]:
    import matplotlib
    import scipy
    return {"pumactl": pumactl.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "pyyaml": yaml.__version__, "matplotlib": matplotlib.__version__}


def run_record(outcome: RunOutcome, command: list[str], wall_time: float, run: int = 0) -> dict:
    """The content of ``run.json``."""
    r, setup = outcome.result, outcome.setup
    diverged = r.status[run] == "diverged"
    dist = setup.disturbance
    record = {
        "status": str(r.status[run]),
        "divergence": ({"time": float(r.diverged_time[run]), "joint": int(r.diverged_joint[run])}
                       if diverged else None),
        "scenario": outcome.scenario.name,
        "seed": outcome.scenario.seed,
        "command": command,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "wall_time_s": {"simulation": round(outcome.sim_wall_time, 4),
                        "total": round(wall_time, 4)},
        "samples": int(len(r.t)),
        "versions": versions(),
        "git_sha": git_sha(),
        "plant_params": setup.plant.params.as_dict(),
        "model_params": setup.model.params.as_dict(),
        "disturbance": {"inject": dist.inject, "sigma": dist.sigma[run].tolist(),
                        "unit": {"torque": "N m", "position": "rad"}.get(dist.inject)},
    }
    counts = getattr(setup.controller, "saturation_counts", None)
    if counts is not None:  # arithmetic: fixed: clamping events per signal, joints 1..3
        record["fixed_point_saturations"] = {
            k: v[run].tolist() for k, v in sorted(counts().items()) if v[run].any()}
    return record


def utc_stamp() -> str:
    """The time stamp of output folder names, e.g. 20261213T221500Z."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "run"


def prepare_root(root: Path) -> None:
    """Create the output root (before a long simulation, so a bad path fails at once)."""
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PumactlError(f"{root}: cannot create the output folder: {err.strerror}") from None
    if not os.access(root, os.W_OK):
        raise PumactlError(f"{root}: the output folder is not writable")


def write_run(
    outcome: RunOutcome,
    root: Path,
    *,
    command: list[str],
    wall_time: Callable[[], float],
    plots: bool,
    timeseries: bool = True,
) -> Path:
    """Write the run folder for run 0 of ``outcome`` under ``root``; return its path.

    Raises
    ------
    PumactlError
        If the output root cannot be created or written.
    """
    prepare_root(root)
    base = f"{utc_stamp()}-{_safe_name(outcome.scenario.name)}"
    tmp = root / f".tmp-{base}-{uuid.uuid4().hex[:8]}"
    try:
        tmp.mkdir()
        (tmp / "config.resolved.yaml").write_text(
            yaml.safe_dump(resolved_dict(outcome.scenario), sort_keys=False), encoding="utf-8")
        (tmp / "metrics.json").write_text(
            json.dumps(outcome.metrics.for_run(0), indent=2) + "\n", encoding="utf-8")
        if timeseries:
            write_timeseries(tmp / "timeseries.csv", timeseries_table(outcome),
                             tuple(outcome.result.extras))
        if plots:
            from pumactl.plots import write_figures  # matplotlib is slow to import
            write_figures(outcome.result, tmp / "figures", title=outcome.scenario.name)
        (tmp / "run.json").write_text(
            json.dumps(run_record(outcome, command, wall_time()), indent=2) + "\n",
            encoding="utf-8")
        final = _free_name(root, base)
        os.rename(tmp, final)
    except BaseException as err:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(err, OSError):
            raise PumactlError(f"{root}: cannot write the run folder: {err}") from None
        raise
    return final


def _free_name(root: Path, base: str) -> Path:
    candidate = root / base
    i = 2
    while candidate.exists():
        candidate = root / f"{base}-{i}"
        i += 1
    return candidate


def command_line() -> list[str]:
    return [Path(sys.argv[0]).name, *sys.argv[1:]]
