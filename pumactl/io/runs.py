"""Run folders: resolved config, run record, time series, metrics and figures.

A run folder is assembled under a hidden temporary name in the output root and
renamed into place only when complete, so an interrupted or failed write
leaves no half-written run behind.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

import pumactl
from pumactl.batch.runner import RunOutcome
from pumactl.io import jobs
from pumactl.io.files import prepare_root, safe_name, staged_folder, utc_stamp
from pumactl.io.tables import write_array
from pumactl.sim import RECORDED_SIGNALS, timeseries_header
from pumactl.spec import PumactlError, resolved_dict


def write_timeseries(path: Path, table: np.ndarray, extras: tuple[str, ...] = ()) -> None:
    """``timeseries.csv``: the table of :meth:`SimResult.timeseries` with its header."""
    joints = (table.shape[1] - 1) // (len(RECORDED_SIGNALS) + len(extras))
    write_array(path, timeseries_header(extras, joints), table)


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
    dist = setup.disturbance
    record = {
        "status": str(r.status[run]),
        "divergence": r.divergence(run),
        "scenario": outcome.scenario.name,
        "seed": outcome.scenario.seed,
        "command": command,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "wall_time_s": {"simulation": round(outcome.sim_wall_time, 4),
                        "total": round(wall_time, 4)},
        "samples": int(len(r.t)),
        "versions": versions(),
        "git_sha": git_sha(),
        **({"plant_params": setup.plant.params.as_dict(),
            "model_params": setup.model.params.as_dict()} if hasattr(setup.plant, "params")
           else {"arm": setup.plant.describe()}),  # an arm of plant.arm
        "disturbance": {"inject": dist.inject, "sigma": dist.sigma[run].tolist(),
                        "unit": {"torque": "N m", "position": "rad"}.get(dist.inject)},
    }
    counts = setup.controller.saturation_counts()
    if counts:  # arithmetic: fixed: clamping events per signal, joints 1..3
        record["fixed_point_saturations"] = {
            k: v[run].tolist() for k, v in sorted(counts.items()) if v[run].any()}
    return record


def write_run(
    outcome: RunOutcome,
    root: Path,
    *,
    command: list[str],
    wall_time: Callable[[], float],
    plots: bool,
    keep_series: bool = True,
) -> Path:
    """Write the run folder for run 0 of ``outcome`` under ``root``; return its path.

    Raises
    ------
    PumactlError
        If the output root cannot be created or written.
    """
    prepare_root(root)
    # claimed, so two runs started in the same second get -2 rather than one name
    final = jobs.claim_new(root, f"{utc_stamp()}-{safe_name(outcome.scenario.name)}")
    try:
        expect = ("config.resolved.yaml", "metrics.json", "run.json",
                  *(("timeseries.csv",) if keep_series else ()))
        with staged_folder(final, expect) as tmp:
            (tmp / "config.resolved.yaml").write_text(
                yaml.safe_dump(resolved_dict(outcome.scenario), sort_keys=False),
                encoding="utf-8")
            (tmp / "metrics.json").write_text(
                json.dumps(outcome.metrics.for_run(0), indent=2) + "\n", encoding="utf-8")
            if keep_series:
                write_timeseries(tmp / "timeseries.csv", outcome.result.timeseries(0),
                                 tuple(outcome.result.extras))
            if plots:
                from pumactl.io.figures import write_figures  # matplotlib is slow to import
                write_figures(outcome.result, tmp / "figures", title=outcome.scenario.name)
            (tmp / "run.json").write_text(
                json.dumps(run_record(outcome, command, wall_time()), indent=2) + "\n",
                encoding="utf-8")
    except OSError as err:
        raise PumactlError(f"{root}: cannot write the run folder: {err}") from None
    finally:
        jobs.release(final)
    return final


def command_line() -> list[str]:
    return [Path(sys.argv[0]).name, *sys.argv[1:]]
