"""The ``pumactl`` command line: parse, load, call the library, print. No numerics here.

Exit codes: 0 success; 2 bad input (one line on stderr, nothing written);
3 the simulation diverged (the run folder is written, with status "diverged").
"""

from __future__ import annotations

import functools
import json
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer

import pumactl
from pumactl.spec.errors import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    PumactlError,
    exit_code,
    reason,
)
from pumactl.spec.errors import EXIT_FAILED as EXIT_DIVERGED  # run: diverged; sweep: a bound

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
        raise _fail(reason(err, target[0]), exit_code(err)) from None
    except KeyboardInterrupt:
        if target[0] is None or not target[0].exists():
            # stopped before its first result was saved: the new folder was removed
            typer.echo(f"interrupted before any {kept[:-1]} finished: nothing was written",
                       err=True)
        else:
            typer.echo(f"interrupted: finished {kept} are kept in {target[0]}; continue "
                       f"with pumactl {command} {spec} --out {target[0]} --resume", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None


def _compile_notice() -> None:
    """Say why the first run after an install is slower than the next ones."""
    from pumactl.sim import kernel

    if not kernel.is_compiled_on_disk():
        typer.echo("compiling the simulation kernel (first run after install only, "
                   "about a minute)...", err=True)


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
    from pumactl.app import report
    from pumactl.batch import limits, runner
    from pumactl.io import files
    from pumactl.io import runs as io
    from pumactl.spec import load

    outcome = None
    try:
        config = _config_path(config)
        scenario = load(config, set_ or [])
        limits.check(scenario, str(config))
        root = out if out is not None else Path(scenario.output.dir)
        files.prepare_root(root)
        _compile_notice()
        outcome = runner.run_scenario(scenario)
        folder = io.write_run(outcome, root, command=io.command_line(),
                              wall_time=lambda: time.perf_counter() - started,
                              plots=scenario.output.plots and not no_plots,
                              keep_series=scenario.output.series)
    except (PumactlError, OSError) as err:
        # the folder could not be written; if the run had diverged, say that too (exit 3)
        diverged = report.divergence(outcome) if outcome is not None else None
        if diverged:
            raise _fail(f"{reason(err)}; and the run had {diverged}", EXIT_DIVERGED) from None
        raise _fail(reason(err)) from None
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
def arm(name: Annotated[str, typer.Argument(
        help="A URDF file, a DH table (YAML), or a shipped arm: puma560_6dof, ur5.",
        show_default=False, metavar="ARM")],
        lumped: Annotated[bool, typer.Option(
            "--lumped", help="A URDF's inertias are identified values: keep positive "
            "definiteness, drop the triangle inequality.")] = False) -> None:
    """Read a serial arm and print its joints and dynamics at two poses; write nothing."""
    from pumactl.plant import arm_files

    try:
        chain = arm_files.load(name, consistency="lumped" if lumped else "strict")
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None
    for line in arm_files.summary(chain):
        typer.echo(line)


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
        raise _fail(reason(err)) from None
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
        from pumactl.io import jobs

        folder = jobs.output_folder(out, "reproduce")
        folder.mkdir(parents=True, exist_ok=True)
        experiments = rep.run_all(folder, quick=quick, executor=executor, workers=workers,
                                  tuned=tuned, progress=lambda text: typer.echo(text, err=True))
        report = rep.write_report(experiments, folder, quick=quick)
    except (PumactlError, OSError) as err:
        raise _fail(reason(err, folder)) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo(f"report: {report}")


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
        raise _fail(reason(err)) from None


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
    from pumactl.io.shipped_copy import copy_shipped

    try:
        names = copy_shipped(dest)
    except (PumactlError, OSError) as err:
        raise _fail(reason(err)) from None
    typer.echo(f"{len(names)} configs copied to {dest}")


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


class _PluginCommands:
    """What a plugin's ``commands(app)`` is given: ``command(name)`` as on a Typer app,
    each command wrapped in the core's conventions (a ``PumactlError`` or an OS error
    is the one line with exit 2; Ctrl-C is exit 130)."""

    def __init__(self, target: typer.Typer) -> None:
        self.target = target

    def command(self, name: str, **kwargs):
        def decorate(fn):
            @functools.wraps(fn)
            def wrapped(*args, **kw):
                try:
                    return fn(*args, **kw)
                except (PumactlError, OSError) as err:
                    raise _fail(reason(err), exit_code(err)) from None
                except KeyboardInterrupt:
                    typer.echo("interrupted", err=True)
                    raise typer.Exit(EXIT_INTERRUPTED) from None
            return self.target.command(name, **kwargs)(wrapped)
        return decorate


_plugins_added = False


def add_plugin_commands() -> None:
    """Add each plugin's commands (the FPGA side's export-vhdl, hdl-report, hdl-explore
    and hdl-ranges), found through the registry: this package imports none of them.
    Once per process; :func:`main` calls it."""
    global _plugins_added
    if _plugins_added:
        return
    _plugins_added = True
    from pumactl.spec import registry

    for plugin in registry.plugins():
        if plugin.commands is not None:
            plugin.commands(_PluginCommands(app))


def _core_command(args: list[str]) -> bool:
    """Whether ``args`` name one of this module's commands (or ``--version``): then the
    plugins' commands are not needed, and loading the plugins (pydantic, the plugin's
    own imports) is not paid for by ``pumactl --version`` or ``pumactl configs``."""
    if not args:
        return False
    return args[0] == "--version" or args[0] in _command_names()


def _command_names() -> set[str]:
    """The commands and command groups registered on ``app`` so far."""
    return ({c.name or c.callback.__name__ for c in app.registered_commands}
            | {g.name for g in app.registered_groups})


def _missing_command_hint(args: list[str]) -> str:
    """A command that is not there, when a plugin did not load: say which plugin and why,
    in the same line (the plugins have been asked for their commands by then)."""
    from pumactl.spec import registry

    asked = args[0] if args and not args[0].startswith("-") else None
    failed = registry.failures() if asked and asked not in _command_names() else []
    if not failed:
        return ""
    return (f"; {'; '.join(failed)}, so its commands are missing (reinstall pumactl: "
            "pip install pumactl)")


_show_warning = warnings.showwarning


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """pumactl's own warnings (a deprecated key, a plugin that did not load) as one
    ``warning:`` line on stderr; any other warning as Python shows it."""
    if category.__module__.startswith("pumactl."):
        typer.echo(f"warning: {message}", err=True)
    else:
        _show_warning(message, category, filename, lineno, file, line)


def _terminate_as_interrupt(signum, frame) -> None:
    """SIGTERM (a scheduler, ``kill``) is handled as Ctrl-C: what is finished is kept."""
    raise KeyboardInterrupt


def main() -> None:
    """Console-script entry point."""
    import signal

    signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    warnings.showwarning = _one_line_warning
    if not _core_command(sys.argv[1:]):
        add_plugin_commands()  # a plugin's command, --help, or a name to look up
    from pumactl.io import lock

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
        typer.echo(f"error:{command}: {' '.join(message.split())} (see --help)"
                   f"{_missing_command_hint(sys.argv[1:])}", err=True)
        sys.exit(getattr(err, "exit_code", EXIT_BAD_INPUT))
    finally:
        lock.release_all()  # every output folder this command claimed is free again

    sys.exit(code if isinstance(code, int) else 0)
