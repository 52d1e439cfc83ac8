"""``pumactl sweep``, ``tune`` and ``reproduce``: the commands that run many scenarios,
resumable. Parse, call the library, print."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pumactl.app import cli_run  # noqa: F401  (the single-scenario commands list first)
from pumactl.app.cli_common import (
    EXIT_DIVERGED,
    EXIT_INTERRUPTED,
    ExecutorOpt,
    NoPlotsOpt,
    SchedulerOpt,
    WorkersOpt,
    _check_resumable_options,
    _compile_notice,
    _config_path,
    _fail,
    _resumable,
    app,
)
from pumactl.app.cli_progress import _progress
from pumactl.spec.errors import PumactlError, reason


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="Sweep YAML file.", show_default=False,
                                         metavar="SWEEP")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Sweep folder (default: results/sweeps/<time>-<name>).")] = None,
    workers: WorkersOpt = None,
    executor: ExecutorOpt("process (local pool), dask, or serial (in this process).")
        = "process",
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue the sweep in --out, skipping finished runs.")] = False,
    no_plots: NoPlotsOpt = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
        = False,
) -> None:
    """Run many scenarios from a sweep spec: summary.csv, aggregate.json and figures."""
    from pumactl.app import sweep as sweep_mod

    _check_resumable_options(executor, resume, out, "sweep")
    with _resumable("sweep", spec, "runs", out) as target:
        plan = sweep_mod.load(_config_path(spec))
        target[0] = out if out is not None else sweep_mod.default_folder(Path("results"), plan)
        _compile_notice()
        with _progress(enabled=not no_progress) as (on_start, on_done):
            outcome = sweep_mod.run_sweep(plan, target[0], resume=resume, executor=executor,
                                          workers=workers, scheduler=scheduler,
                                          plots=not no_plots, on_start=on_start,
                                          on_done=on_done)
    typer.echo(f"{outcome.total} runs ({outcome.skipped} reused from an earlier run of this "
               f"sweep); summary: {outcome.folder / 'summary.csv'}")
    if outcome.violations:
        typer.echo(f"{len(outcome.violations)} problem(s):")
        for line in outcome.violations[:20]:
            typer.echo(f"  {line}")
        if len(outcome.violations) > 20:
            typer.echo(f"  ... and {len(outcome.violations) - 20} more (see summary.csv)")
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def tune(
    spec: Annotated[Path, typer.Argument(help="Tune spec YAML file.", show_default=False,
                                         metavar="SPEC")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Tune folder (default: results/tune/<time>-<name>).")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue the search in --out from its last finished generation.")]
        = False,
    workers: WorkersOpt = None,
    executor: ExecutorOpt("serial (this process, the kernel on every core; the default), "
                          "process (local pool) or dask.") = "serial",
    scheduler: SchedulerOpt = None,
    no_plots: NoPlotsOpt = False,
) -> None:
    """Search a scenario's gains (CMA-ES, DE or NSGA-II) over Monte Carlo samples, check
    them on held-out samples: best.yaml, history.csv, TUNE.md and figures."""
    from pumactl.app import sweep as sweep_mod
    from pumactl.app import tune as tune_mod

    _check_resumable_options(executor, resume, out, "search")

    def progress(generation: int, replayed: int, best: float) -> None:
        how = "replayed from the checkpoint" if generation < replayed else "evaluated"
        what = (f"lowest {plan.spec.objective.names[0]}" if plan.spec.objective.multi
                else "best objective")
        typer.echo(f"generation {generation}: {how}; {what} so far {best:.6g}", err=True)

    with _resumable("tune", spec, "generations", out) as target:
        if scheduler:
            sweep_mod.check_scheduler(scheduler)
        plan = tune_mod.load(_config_path(spec))
        target[0] = out if out is not None else tune_mod.default_folder(Path("results"), plan)
        _compile_notice()
        outcome = tune_mod.run_tune(plan, target[0], resume=resume, executor=executor,
                                    workers=workers, scheduler=scheduler, plots=not no_plots,
                                    on_generation=progress)
    folder = target[0]
    if outcome.best_score is None:
        typer.echo(f"no feasible candidate in {outcome.evaluations} evaluations; see "
                   f"{folder / 'TUNE.md'}")
        raise typer.Exit(EXIT_DIVERGED)
    from pumactl.app.tune_report import show_value

    typer.echo("best: " + ", ".join(f"{k} = {show_value(v)}" for k, v in outcome.best.items()))
    held = outcome.held_out
    if held is not None:
        for row in held.rows:
            if row.objective:
                pr = row.comparison
                typer.echo(f"held out ({pr.n} samples), {row.quantity}: tuned {pr.mean_a:.4g}, "
                           f"{plan.spec.held_out.baseline_label} {pr.mean_b:.4g}, difference "
                           f"{pr.difference:.3g} ± {pr.standard_error:.2g}, {pr.wins} wins of "
                           f"{pr.n}")
    typer.echo(f"{outcome.evaluations} evaluations in {outcome.seconds:.1f} s; report: "
               f"{folder / 'TUNE.md'}; scenario: {folder / 'best.yaml'}")


@app.command()
def reproduce(
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: results/reproduce/<time>).")] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Short runs and 3 seeds: a smoke test, not the figures to quote.")]
        = False,
    workers: WorkersOpt = None,
    executor: ExecutorOpt("process, dask or serial.") = "process",
    tuned: Annotated[Path | None, typer.Option(
        "--tuned", help="Table 3's tuned row from this best.yaml (default: run pumactl tune "
                        "on configs/tune/boundary_layer.yaml; --quick: tune/ci.yaml).")] = None,
) -> None:
    """Regenerate the paper's Table 3 (A = 0, A = 30, tuned) and Figs. 5, 7, 9:
    REPRODUCTION.md, CSV and figures."""
    from pumactl.app import reproduce as rep
    from pumactl.app import reproduce_report

    folder = out  # named in an OS error before the folder is chosen
    try:
        if tuned is not None:
            tuned = _config_path(tuned)
            rep.tuned_sweep(tuned)  # a bad --tuned fails here, before any folder or run
        from pumactl.io import jobs

        folder = jobs.output_folder(out, "reproduce")
        folder.mkdir(parents=True, exist_ok=True)
        experiments = rep.run_all(folder, quick=quick, executor=executor, workers=workers,
                                  tuned=tuned, progress=lambda text: typer.echo(text, err=True))
        report = reproduce_report.write_report(experiments, folder, quick=quick)
    except (PumactlError, OSError) as err:
        raise _fail(reason(err, folder)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo(f"report: {report}")
