"""The ``pumactl`` command line: parse, load, call the library, print. No numerics here.

Exit codes: 0 success; 2 bad input (one line on stderr, nothing written);
3 the simulation diverged (the run folder is written, with status "diverged").
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

import pumactl
from pumactl.spec.errors import PumactlError

EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3   # run: the simulation diverged; sweep: a run diverged or broke a bound
EXIT_INTERRUPTED = 130

app = typer.Typer(
    name="pumactl",
    help="PUMA 560 sliding-mode control: simulate scenarios, measure, export to FPGA.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


def _problem(err: Exception, where: Path | None = None) -> str:
    """One line for a user-fixable error: our own, or the OS refusing a file (a full
    disk, a read-only folder, a path that vanished), named by the file, else by the
    command's output folder ``where``."""
    if isinstance(err, OSError):
        name = err.filename or where or "the output folder"
        return f"{name}: {err.strerror or err}"
    return str(err)


def _output_folder(out: Path | None, kind: str, name: str = "") -> Path:
    """``--out``, or results/<kind>/<UTC time>[-name]; refuse a folder with content.

    Raises
    ------
    PumactlError
        If the folder exists and is not empty (nothing is overwritten or deleted).
    """
    from pumactl.io import files

    if out is not None:
        return files.claim_folder(out)
    return files.default_folder(Path("results"), kind, name)


def _config_path(config: Path) -> Path:
    """CONFIG as given, or the shipped config of that name (``configs/fpga.yaml`` works
    from any folder once pumactl is installed)."""
    from pumactl.spec import shipped

    return shipped.resolve(config)


def _check_resumable_options(executor: str, resume: bool, out: Path | None, what: str) -> None:
    """The options ``sweep`` and ``tune`` share, checked before anything is read."""
    if executor not in ("process", "dask", "serial"):
        raise _fail(f"--executor: must be process, dask or serial, got {executor!r}")
    if resume and out is None:
        raise _fail(f"--resume needs --out, the folder of the {what} to continue")


@contextmanager
def _resumable(command: str, spec: Path, kept: str, out: Path | None
               ) -> Iterator[list[Path | None]]:
    """Run a resumable command's body: a user-fixable error is one line naming the output
    folder, and Ctrl-C or SIGTERM says what is kept and how to continue. Yields a
    one-item list the body sets to the output folder once it is chosen (``--out`` until
    then, so an OS error before the choice still names it)."""
    target: list[Path | None] = [out]
    try:
        yield target
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err, target[0])) from None
    except KeyboardInterrupt:
        typer.echo(f"interrupted: finished {kept} are kept in {target[0]}; continue with "
                   f"pumactl {command} {spec} --out {target[0]} --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None


def _compile_notice() -> None:
    """Say why the first run after an install is slower than the next ones."""
    from pumactl.sim import kernel

    if not kernel.is_compiled_on_disk():
        typer.echo("compiling the simulation kernel (first run after install only, "
                   "a few seconds)...", err=True)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"pumactl {pumactl.__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
) -> None:
    """PUMA 560 sliding-mode control: simulate scenarios, measure, export to FPGA."""


ConfigArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False,
                                           metavar="CONFIG")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a key, e.g. --set controller.K=300 (value read as YAML).",
    metavar="KEY=VALUE")]


@app.command()
def run(
    config: ConfigArg,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output root (default: the scenario's output.dir, 'results').")] = None,
    set_: SetOpt = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print metrics as JSON.")] = False,
) -> None:
    """Simulate a scenario and write a run folder with metrics, time series and figures."""
    started = time.perf_counter()
    from pumactl import spec as config_mod
    from pumactl.app import report
    from pumactl.batch import limits, runner
    from pumactl.io import files
    from pumactl.io import runs as io

    outcome = None
    try:
        config = _config_path(config)
        scenario = config_mod.load(config, set_ or [])
        limits.check(scenario, str(config))
        root = out if out is not None else Path(scenario.output.dir)
        files.prepare_root(root)
        _compile_notice()
        outcome = runner.run_scenario(scenario)
        folder = io.write_run(outcome, root, command=io.command_line(),
                              wall_time=lambda: time.perf_counter() - started,
                              plots=scenario.output.plots and not no_plots,
                              timeseries=scenario.output.timeseries)
    except (PumactlError, OSError) as err:
        # the folder could not be written; if the run had diverged, say that too (exit 3)
        if outcome is not None and outcome.result.status[0] == "diverged":
            raise _fail(f"{_problem(err)}; and the run had {report.status_line(outcome)[8:]}",
                        EXIT_DIVERGED) from None
        raise _fail(_problem(err)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted: nothing was written (a run folder appears only when "
                   "complete)", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    metrics = outcome.metrics.for_run(0)
    if as_json:
        typer.echo(json.dumps({**metrics, "run_dir": str(folder)}, indent=2))
    else:
        typer.echo(report.metrics_table(metrics))
        typer.echo(report.status_line(outcome))
        typer.echo(f"run folder: {folder}")
    if metrics["status"] == "diverged":
        if as_json:
            typer.echo(report.status_line(outcome), err=True)
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def validate(config: Annotated[Path, typer.Argument(
        help="A scenario, sweep spec or FPGA config (YAML).", show_default=False,
        metavar="CONFIG")], set_: SetOpt = None) -> None:
    """Check a scenario or a sweep spec without running it; write nothing.

    A sweep spec is expanded and every run validated; the run count, the batches
    and the memory estimate are printed.
    """
    from pumactl.app import validation

    try:
        lines = validation.validate(_config_path(config), set_ or [])
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err)) from None
    for line in lines:
        typer.echo(line)


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="Sweep YAML file.", show_default=False,
                                         metavar="SWEEP")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Sweep folder (default: results/sweeps/<time>-<name>).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", min=1, help="Worker processes (default: the core count).")] = None,
    executor: Annotated[str, typer.Option(
        "--executor", help="process (local pool), dask, or serial (in this process).")]
        = "process",
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address, tcp://host:port (implies dask).")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue the sweep in --out, skipping finished runs.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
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
    workers: Annotated[int | None, typer.Option(
        "--workers", min=1, help="Worker processes of process or dask (default: the core "
                                 "count).")] = None,
    executor: Annotated[str, typer.Option(
        "--executor", help="serial (this process, the kernel on every core; the default), "
                           "process (local pool) or dask.")] = "serial",
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address, tcp://host:port (implies dask).")] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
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
        for name, pr in held.pairs.items():
            if name.startswith("objective"):
                typer.echo(f"held out ({pr.n} samples), {name}: tuned {pr.mean_a:.4g}, "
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
    workers: Annotated[int | None, typer.Option("--workers", min=1,
                                                help="Worker processes.")] = None,
    executor: Annotated[str, typer.Option("--executor",
                                          help="process, dask or serial.")] = "process",
    tuned: Annotated[Path | None, typer.Option(
        "--tuned", help="Table 3's tuned row from this best.yaml (default: run pumactl tune "
                        "on configs/tune/boundary_layer.yaml; --quick: tune/ci.yaml).")] = None,
) -> None:
    """Regenerate the paper's Table 3 (A = 0, A = 30, tuned) and Figs. 5, 7, 9:
    REPRODUCTION.md, CSV and figures."""
    from pumactl.app import reproduce as rep

    folder = out  # named in an OS error before the folder is chosen
    try:
        if tuned is not None:
            tuned = _config_path(tuned)
            rep.tuned_sweep(tuned)  # a bad --tuned fails here, before any folder or run
        folder = _output_folder(out, "reproduce")
        folder.mkdir(parents=True, exist_ok=True)
        experiments = rep.run_all(folder, quick=quick, executor=executor, workers=workers,
                                  tuned=tuned, progress=lambda text: typer.echo(text, err=True))
        report = rep.write_report(experiments, folder, quick=quick)
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err, folder)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo(f"report: {report}")


DEFAULT_FPGA_CONFIG = "fpga.yaml"  # a shipped config (pumactl.spec.shipped)


def _fpga_config(config: Path | None) -> Path:
    from pumactl.spec import shipped

    return shipped.path(DEFAULT_FPGA_CONFIG) if config is None else _config_path(config)


@app.command("export-vhdl")
def export_vhdl(
    config: Annotated[Path | None, typer.Argument(
        help="Scenario YAML with the controller and its hdl section (default: "
        "configs/fpga.yaml).", show_default=False, metavar="[CONFIG]")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Export folder (default: results/fpga/<name>-<time>).")] = None,
    set_: SetOpt = None,
    vectors: Annotated[int, typer.Option("--vectors", min=1, max=1_000_000,
                                         help="Test vectors for the testbench.")] = 2000,
    no_check: Annotated[bool, typer.Option("--no-check",
                                           help="Do not run the testbench in GHDL.")] = False,
    no_synth: Annotated[bool, typer.Option("--no-synth",
                                           help="Skip the Yosys synthesis report.")] = False,
) -> None:
    """Export the controller as VHDL and Verilog with a self-checking testbench."""
    from pumactl import spec as config_mod

    path = _fpga_config(config)
    try:
        scenario = config_mod.load(path, set_ or [])
        from hdl_gen.export import export

        folder = _output_folder(out, "fpga", scenario.name)
        folder.parent.mkdir(parents=True, exist_ok=True)
        manifest = export(scenario, folder, source=str(path), n_vectors=vectors,
                          check=not no_check, progress=lambda t: typer.echo(t, err=True))
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err)) from None
    try:
        _report(folder, not no_synth)
    except (PumactlError, OSError) as err:
        raise _fail(f"the export in {folder} is complete, but its report is not: "
                    f"{_problem(err)}") from None
    typer.echo((folder / "operators.md").read_text())
    g = manifest["checks"].get("ghdl")
    if g and g.get("ran"):
        verdict = "bit-exact" if g["passed"] else f"{g['mismatches']} MISMATCHES"
        typer.echo(f"GHDL: {g['vectors']} vectors, {verdict} with the integer model")
    elif g:
        typer.echo(f"not checked in GHDL: {g['reason']}")
    typer.echo(f"export folder: {folder}")
    if g and g.get("ran") and not g["passed"]:
        raise typer.Exit(EXIT_DIVERGED)


def _report(folder: Path, run_synthesis: bool) -> None:
    from hdl_gen import report as hdl_report

    rep = hdl_report.build(folder, run_synthesis=run_synthesis,
                           progress=lambda t: typer.echo(t, err=True))
    table = hdl_report.terminal_table(rep)
    if not table.startswith(hdl_report.fit_line(rep)):
        typer.echo(hdl_report.fit_line(rep))  # the first line says whether it fits
    typer.echo(table)
    typer.echo(f"report: {folder / 'report.md'}")


@app.command("hdl-report")
def hdl_report_cmd(
    folder: Annotated[Path, typer.Argument(help="An export-vhdl folder.", show_default=False,
                                           metavar="DIR")],
    no_synth: Annotated[bool, typer.Option("--no-synth", help="Skip Yosys.")] = False,
) -> None:
    """(Re)build report.json and report.md of an existing export folder."""
    if not (folder / "manifest.json").is_file():
        raise _fail(f"{folder}: not an export folder (no manifest.json)")
    try:
        _report(folder, not no_synth)
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err)) from None


@app.command("hdl-explore")
def hdl_explore(
    config: Annotated[Path | None, typer.Argument(
        help="Scenario YAML (default: configs/fpga.yaml).", show_default=False,
        metavar="[CONFIG]")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: results/explore/<time>).")] = None,
    quick: Annotated[bool, typer.Option(
        "--quick", help="Two designs and 2 s runs: a smoke test.")] = False,
    budget: Annotated[float, typer.Option(
        "--budget", min=0.0, max=1.0,
        help="Error budget: tracking RMS within this fraction of float.")] = 0.05,
    workers: Annotated[int, typer.Option("--workers", min=1, help="Worker processes.")] = 2,
) -> None:
    """Explore word length, architecture, pipelining and gains: accuracy against area and speed."""
    from pumactl import spec as config_mod

    path = _fpga_config(config)
    folder = out  # named in an OS error before the folder is chosen
    try:
        folder = _output_folder(out, "explore")
        from hdl_gen.fixed import from_scenario

        # bad input before any folder exists: the FPGA datapath must be derivable
        from_scenario(config_mod.load(path), str(path))
        from hdl_gen import explore

        result = explore.run(str(path), folder, quick=quick, budget=budget, workers=workers,
                             progress=lambda t: typer.echo(t, err=True))
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err, folder)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo((folder / "explore.md").read_text())
    typer.echo(f"explore folder: {folder}")
    if not any(result["recommendation"].values()):
        raise typer.Exit(EXIT_DIVERGED)


@app.command("hdl-ranges")
def hdl_ranges(
    config: Annotated[Path | None, typer.Argument(
        help="FPGA scenario (default: configs/fpga.yaml).", show_default=False,
        metavar="[CONFIG]")] = None,
    sweep: Annotated[Path | None, typer.Option(
        "--sweep", help="Monte Carlo sweep applied to CONFIG (its base is replaced by "
        "CONFIG; default: configs/sweeps/hdl_ranges.yaml).")] = None,
    margin: Annotated[float, typer.Option(
        "--margin", min=1.0, max=100.0, help="Proposed range = margin x largest seen.")] = 1.25,
    samples: Annotated[int | None, typer.Option(
        "--samples", min=1, help="Cap the sweep's Monte Carlo samples.")] = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output folder (default: results/hdl-ranges/<time>).")] = None,
) -> None:
    """Propose hdl.ranges from the closed loop over a Monte Carlo sweep, with the word
    lengths they imply and the saturations they would have had."""
    from pumactl import spec as config_mod
    from pumactl.spec import shipped

    path = _fpga_config(config)
    sweep_path = shipped.path("sweeps/hdl_ranges.yaml") if sweep is None else \
        _config_path(sweep)
    folder = out
    try:
        from hdl_gen.fixed import from_scenario

        from_scenario(config_mod.load(path), str(path))  # bad input before any folder
        from pumactl.batch import plan

        plan.load(sweep_path, base=path, max_samples=1)
        folder = _output_folder(out, "hdl-ranges")
        from hdl_gen import ranges

        ranges.run(path, sweep_path, folder, margin=margin, max_samples=samples,
                   progress=lambda t: typer.echo(t, err=True))
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err, folder)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo((folder / "ranges.md").read_text())
    typer.echo((folder / "ranges.yaml").read_text())
    typer.echo(f"hdl-ranges folder: {folder}")


@app.command()
def schema(
    kind: Annotated[str, typer.Argument(help="scenario, sweep or tune.", show_default=True,
                                        metavar="[scenario|sweep|tune]")] = "scenario",
) -> None:
    """Print the JSON Schema of scenario files (or of sweep or tune specs), for editors."""
    from pumactl.spec import json_schema

    try:
        typer.echo(json.dumps(json_schema(kind), indent=1))
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err)) from None


configs_app = typer.Typer(help="The shipped configs: list them, or copy them out to edit.",
                          invoke_without_command=True, no_args_is_help=False)
app.add_typer(configs_app, name="configs")


@configs_app.callback()
def configs_list(ctx: typer.Context) -> None:
    """List the shipped configs (scenarios, sweeps, the FPGA config)."""
    if ctx.invoked_subcommand is not None:
        return
    from pumactl.spec import shipped

    typer.echo(f"shipped configs in {shipped.root()}:")
    for name in shipped.names():
        typer.echo(f"  {name}")
    typer.echo("copy them out to edit: pumactl configs copy DIR")


@configs_app.command("copy")
def configs_copy(
    dest: Annotated[Path, typer.Argument(help="A new (or empty) folder.", show_default=False,
                                         metavar="DIR")],
) -> None:
    """Copy every shipped config into DIR, keeping the folders (sweeps find their bases)."""
    from pumactl.io import files
    from pumactl.spec import shipped

    try:
        files.claim_folder(dest, hint="choose a new folder")
        copied = files.copy_files(shipped.root(), shipped.names(), dest)
    except (PumactlError, OSError) as err:
        raise _fail(_problem(err)) from None
    typer.echo(f"{len(copied)} configs copied to {dest}")


class _progress:
    """A rich progress bar (runs done, rate, ETA), or nothing."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar = None
        self.task = None

    def __enter__(self):
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[rate]}"), TimeElapsedColumn(),
                                TextColumn("ETA"), TimeRemainingColumn(), transient=False)
            self.bar.__enter__()
        return self.on_start, self.on_done

    def on_start(self, total: int, pending: int) -> None:
        self.started = time.perf_counter()
        self.done = 0
        if self.bar is not None:
            self.task = self.bar.add_task("runs", total=pending, rate="")

    def on_done(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            rate = self.done / max(time.perf_counter() - self.started, 1e-9)
            self.bar.update(self.task, advance=n, rate=f"{rate:.1f} runs/s")

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.__exit__(*exc)


def _terminate_as_interrupt(signum, frame) -> None:
    """SIGTERM (a scheduler, ``kill``) is handled as Ctrl-C: what is finished is kept."""
    raise KeyboardInterrupt


def main() -> None:
    """Console-script entry point."""
    import signal

    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        # not standalone: a usage error comes back to us, to print as the one line
        # every other bad input gets (Typer would draw a box over several lines)
        code = app(standalone_mode=False)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except typer.exceptions.TyperException as err:
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        command = f" {err.ctx.command_path}" if getattr(err, "ctx", None) else ""
        typer.echo(f"error:{command}: {' '.join(message.split())} (see --help)", err=True)
        sys.exit(getattr(err, "exit_code", EXIT_BAD_INPUT))
    sys.exit(code if isinstance(code, int) else 0)
