"""The ``grainflow`` command line: a thin layer over the Python API.

Every command turns bad input into one line on stderr and a non-zero exit status (2 for a bad
scenario or argument, 1 for a run that could not finish, 128 + the signal for a run a signal
interrupted: 130 for Ctrl-C, 143 for SIGTERM); heavy libraries are imported inside
the commands so that ``grainflow --help`` is fast. Notices (a large grid, a long run, what a
``--resume`` found) are printed on stderr as they come (:func:`grainflow.limits.notify`).
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import click

from grainflow import __version__
from grainflow.cli.common import (
    FIGURE_SUFFIXES,
    RESULT_SUFFIXES,
    animation_options,
    at_least_one,
    check_animation_path,
    check_folder,
    check_output,
    compress_option,
    exit_code,
    fail,
    guarded,
    load_scenario,
    one_line_os_errors,
    overwrite_option,
    parse_set,
    playback,
    print_summary,
    read_result,
    refuse_existing,
    run_and_write,
    runner,
    threads_option,
    write_animation,
    write_figure,
)
from grainflow.cli.exporting import export
from grainflow.cli.studies import convergence, study

__all__ = ["entry", "load_scenario", "main"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="grainflow")
@click.pass_context
def main(ctx: click.Context) -> None:
    """Simulate how granular piles form: a standing layer u grows from a rolling layer v."""
    from grainflow import limits

    seen: set[str] = set()

    def say(message: str) -> None:  # notices of large grids, long runs, resumes: once each
        if message not in seen:
            seen.add(message)
            click.echo(message, err=True)

    ctx.with_resource(limits.listen(say))


@main.command()
@click.argument("scenario")
@click.option("--model", "-m", help="Run this model instead of the scenario's [model] name.")
@click.option("--out", "-o", type=click.Path(path_type=Path),
              help="Result: a .nc file (written at the end) or a .zarr store (written frame by "
                   "frame, with checkpoints).")
@click.option("--resume", is_flag=True,
              help="Continue the run in the --out .zarr store from its last checkpoint.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set model.beta=2 (repeatable).")
@click.option("--plot", type=click.Path(path_type=Path), help="Also write a figure (.png).")
@click.option("--animate", type=click.Path(path_type=Path),
              help="Also write an animation of every saved frame (.gif, or .mp4 with ffmpeg).")
@animation_options
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@compress_option
@threads_option
@one_line_os_errors
def run(scenario: str, model: str | None, out: Path | None, resume: bool, sets: tuple[str, ...],
        plot: Path | None, animate: Path | None, fps: float | None,
        size: tuple[int, int] | None, quiet: bool, overwrite: bool, no_compress: bool) -> None:
    """Run SCENARIO (a .toml file or an example's name) and print a summary.

    With --out DIR.zarr, every saved frame is appended as it is made (readable while the run
    goes on) and the run's state is checkpointed every [run] checkpoint_every seconds and at
    Ctrl-C; run the same command with --resume to continue it. --resume on a store with no
    checkpoint says so on stderr and starts a new run (or, if the store holds a finished run,
    keeps it). An existing result is replaced only with --overwrite.
    """
    overrides = parse_set(sets)
    if model:
        overrides["model.name"] = model
    if resume and (out is None or out.suffix.lower() != ".zarr"):
        fail("--resume needs --out DIR.zarr (the store of the run to continue)")
    sc = load_scenario(scenario, overrides)
    check_output(out, "--out", RESULT_SUFFIXES, "results")
    check_output(plot, "--plot", FIGURE_SUFFIXES, "figures")
    check_animation_path(animate)
    if out is not None:
        refuse_existing([out], overwrite, resume)
    ds = run_and_write(sc, out, quiet, sc.model, resume=resume, overwrite=overwrite,
                       compress=not no_compress)
    if plot is not None:
        write_figure([ds], plot, title=sc.name)
    if animate is not None:
        write_animation(ds, animate, sc.name, playback(fps, size, run=sc.run))
    print_summary(ds, out)
    for path in (plot, animate):
        if path is not None:
            click.echo(f"  wrote {path}")


@main.command()
@click.argument("scenario")
@click.option("--model", "-m", help="Check this model instead of the scenario's [model] name.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set model.beta=2 (repeatable).")
def check(scenario: str, model: str | None, sets: tuple[str, ...]) -> None:
    """Validate SCENARIO (with the --model and --set of 'run') without running it."""
    overrides = parse_set(sets)
    if model:
        overrides["model.name"] = model
    sc = load_scenario(scenario, overrides)
    run_spec = sc.run
    click.echo(f"{scenario}: ok — model {sc.model}, n={sc.grid.n}, dx={sc.grid.dx:g}, "
               f"t_end={run_spec.t_end:g}, {len(run_spec.save_times)} saved times")


@main.command()
def models() -> None:
    """List the registered models."""
    from grainflow.models import MODELS

    for name, cls in MODELS.items():
        click.echo(f"{name:24s} {cls.kind:10s} {cls.summary}")


@main.command()
@click.argument("name", required=False)
@click.option("--list", "list_", is_flag=True, help="List the shipped examples.")
@click.option("--model", "-m", "models_", help="Model(s) to run, comma-separated.")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder.")
@animation_options
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@compress_option
@threads_option
@one_line_os_errors
def example(name: str | None, list_: bool, models_: str | None, out: Path,
            fps: float | None, size: tuple[int, int] | None, quiet: bool,
            overwrite: bool, no_compress: bool) -> None:
    """Run the shipped example NAME with its own defaults (or --list them)."""
    from grainflow.examples import list_examples

    if list_ or name is None:
        for key, text in list_examples().items():
            click.echo(f"{key:20s} {text}")
        return
    from grainflow.errors import ScenarioError
    from grainflow.many.compare import parse_models

    sc = load_scenario(name) if not name.endswith(".toml") else fail("give an example's name")
    try:
        names = parse_models(models_ or sc.model, option="--model")
    except ScenarioError as exc:
        fail(str(exc))
    # every model's scenario is valid before anything runs or is written
    scenarios = {m: load_scenario(name, {"model.name": m}) for m in names}
    check_folder(out, f"--out {out}")
    refuse_existing([out / f"{name}-{m}.nc" for m in names], overwrite)
    from grainflow.many import workflows

    title = sc.title
    rate_size = playback(fps, size, run=sc.run)

    def wrote(m: str, ds: Any, path: Path | None) -> None:
        print_summary(ds, path)
        for written in guarded(workflows.example_figures, ds, out, name, m, title, rate_size):
            click.echo(f"  wrote {written}")

    results = workflows.run_models(scenarios, {m: out / f"{name}-{m}.nc" for m in names},
                                   runner(quiet, overwrite, not no_compress), wrote)
    for written in write_figure(list(results.values()), out / f"{name}.png", title=sc.name):
        click.echo(f"wrote {written}")
    growth = workflows.growth_figure(list(results.values()), out / f"{name}-growth.png", title)
    if growth is not None:
        click.echo(f"wrote {growth}")


@main.command()
@click.argument("result", type=click.Path(path_type=Path))
@click.option("--out", "-o", type=click.Path(path_type=Path),
              help="Figure file (.png, .pdf, .svg or .jpg; default: RESULT with .png).")
@click.option("--animate", type=click.Path(path_type=Path),
              help="Also write an animation of every saved frame (.gif, or .mp4 with ffmpeg).")
@animation_options
@one_line_os_errors
def plot(result: Path, out: Path | None, animate: Path | None, fps: float | None,
         size: tuple[int, int] | None) -> None:
    """Plot a result file written by 'grainflow run'."""
    if not result.exists():
        fail(f"{result}: no such file or folder")
    check_output(out or result.with_suffix(".png"), "--out", FIGURE_SUFFIXES, "figures")
    check_animation_path(animate)
    ds = read_result(result)
    out = out or result.with_suffix(".png")
    for written in write_figure([ds], out, title=result.stem):
        click.echo(f"wrote {written}")
    if animate is not None:
        chosen = playback(fps, size, scenario_text=str(ds.attrs.get("scenario", "")))
        click.echo(f"wrote {write_animation(ds, animate, result.stem, chosen)}")


@main.command()
@click.argument("results", nargs=-1, required=True, type=click.Path(path_type=Path),
                metavar="RESULT...")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("report.html"),
              show_default=True, help="The page to write (.html).")
@click.option("--title", help="Title of the page (default: the scenario's title).")
@one_line_os_errors
def report(results: tuple[Path, ...], out: Path, title: str | None) -> None:
    """Write one self-contained HTML page about RESULT (or comparing several): the summary,
    the mass ledger, the figures, the scenario and an interactive view (a time slider, hover
    read-outs of u, v, u+v). It opens in a browser with no server and no network."""
    from grainflow.report import missing_plotly, write_report

    missing = missing_plotly()
    if missing is not None:
        fail(missing)
    check_output(out, "--out", (".html", ".htm"), "reports")
    datasets = [read_result(path) for path in results]
    names = [path.stem for path in results]
    if len(set(names)) < len(names):
        names = [str(path) for path in results]
    click.echo(f"wrote {write_report(datasets, out, names=names, title=title)}")


@main.command()
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("grainflow-demo"),
              show_default=True, help="Output folder.")
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@compress_option
@one_line_os_errors
def demo(out: Path, quiet: bool, overwrite: bool, no_compress: bool) -> None:
    """Run the demonstration: a pile growing under a conveyor, with both discrete models."""
    from grainflow.many.workflows import result_figures, run_models

    check_folder(out, f"--out {out}")
    names = ("discrete-conservative", "discrete")
    refuse_existing([out / f"conveyor-{m}.nc" for m in names], overwrite)
    scenarios = {m: load_scenario("conveyor", {"model.name": m}) for m in names}
    results = run_models(scenarios, {m: out / f"conveyor-{m}.nc" for m in names},
                         runner(quiet, overwrite, not no_compress),
                         lambda m, ds, path: print_summary(ds, path))
    (fig,) = result_figures(list(results.values()), out / "conveyor.png",
                            title="A pile under a conveyor: mass-conserving variant and the "
                                  "paper's equations")
    click.echo(f"wrote {fig}")


@main.command()
@click.argument("scenario")
@click.option("--models", "-m", "models_", required=True, metavar="A,B,C",
              help="Models to run on the same scenario, comma-separated (e.g. hk,modified).")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder: one .nc per model and one figure.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key for every model, e.g. --set grid.n=100.")
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@compress_option
@threads_option
@one_line_os_errors
def compare(scenario: str, models_: str, out: Path, sets: tuple[str, ...], quiet: bool,
            overwrite: bool, no_compress: bool) -> None:
    """Run several models on SCENARIO (a .toml file or an example's name) and compare them."""
    from grainflow.errors import ScenarioError
    from grainflow.many.compare import (
        check_runnable,
        comparison_rows,
        figure_path,
        parse_models,
        plot_comparison,
    )
    from grainflow.many.compare import result_path as _result_path
    from grainflow.many.workflows import run_models

    try:
        names = parse_models(models_)
    except ScenarioError as exc:
        fail(str(exc))
    overrides = parse_set(sets)
    base = load_scenario(scenario, overrides)
    scenarios = {m: load_scenario(scenario, {**overrides, "model.name": m}) for m in names}
    try:
        check_runnable(scenarios)
    except ScenarioError as exc:
        fail(str(exc))
    check_folder(out, f"--out {out}")
    refuse_existing([_result_path(out, base.name, m) for m in scenarios], overwrite)
    results = run_models(scenarios, {m: _result_path(out, base.name, m) for m in scenarios},
                         runner(quiet, overwrite, not no_compress),
                         lambda m, ds, path: print_summary(ds, path))
    for line in comparison_rows(results):
        click.echo(line)
    fig = plot_comparison(results, figure_path(out, base.name), title=base.title)
    click.echo(f"wrote {fig}")


@main.command()
@click.argument("sweep_file", metavar="SWEEP.toml")
@click.option("--out", "-o", type=click.Path(path_type=Path), required=True,
              help="Output folder: runs/<name>.nc for each run and the index sweep.nc.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Dask scheduler to send the runs to, e.g. tcp://host:8786 (default: a local "
                   "cluster of worker processes; 'inline': this process, one run after another).")
@click.option("--workers", type=int, metavar="N", callback=at_least_one("--workers"),
              help="Worker processes of the local cluster (default: the cores, at most one per "
                   "run).")
@click.option("--quiet", "-q", is_flag=True, help="No line per finished run.")
@compress_option
@one_line_os_errors
def sweep(sweep_file: str, out: Path, scheduler: str | None, workers: int | None,
          quiet: bool, no_compress: bool) -> None:
    """Run a base scenario over a grid of parameters (a sweep file) as Dask tasks.

    The sweep file names the base scenario and the keys to vary:
    base = "pile.toml" and a [vary] table such as "model.beta" = [0.5, 1, 2]. Runs whose
    result already exists in --out are not run again, so an interrupted sweep resumes.
    """
    from grainflow.cf import command_line
    from grainflow.errors import ScenarioError, SimulationError
    from grainflow.many.sweeps import Sweep, run_sweep

    if scheduler is not None and workers is not None:
        fail("--workers sets the size of the local cluster; it cannot be used with --scheduler")
    try:
        spec = Sweep.from_toml(sweep_file)
    except ScenarioError as exc:
        fail(str(exc))

    def report(member: Any, row: dict[str, Any], done: int, total: int) -> None:
        if quiet:
            return
        values = " ".join(f"{k}={v}" for k, v in member.values.items())
        what = row["status"] + (" (existing result)" if row.get("reused") else "")
        if row.get("error"):
            what += f": {row['error']}"
        elif "wall_seconds" in row:
            what += f", {row['wall_seconds']:.2f} s"
        click.echo(f"[{done}/{total}] {values}: {what}", err=True)

    try:
        index = run_sweep(spec, out, scheduler=scheduler, workers=workers, on_result=report,
                          compress=not no_compress, history=command_line())
    except ScenarioError as exc:
        fail(str(exc))
    except SimulationError as exc:
        fail(f"{exc}; finished runs are kept in {out} (run again to resume)",
              exit_code(exc))
    except KeyboardInterrupt:
        fail(f"sweep interrupted; finished runs are kept in {out} (run again to resume)",
              128 + signal.SIGINT)
    statuses = [str(v) for v in index["status"].values.ravel()]
    counts = {k: statuses.count(k) for k in dict.fromkeys(statuses)}
    click.echo(f"{len(statuses)} runs: " + ", ".join(f"{n} {k}" for k, n in counts.items()))
    click.echo(f"  wrote {out / 'sweep.nc'}")
    bad = sum(counts.get(k, 0) for k in ("failed", "invalid", "error", "interrupted", "not run"))
    if bad:
        fail(f"{bad} of {len(statuses)} runs did not finish; see 'status' and 'error' in "
              f"{out / 'sweep.nc'}", code=1)


@main.command("compile")
@click.option("--all", "every", is_flag=True,
              help="Also the 2-D discrete models' stencils of 8 and 16 directions.")
def compile_(every: bool) -> None:
    """Compile the kernels of every model ahead of time (once per machine).

    Runs every model for two steps on a tiny 1-D and 2-D table, with no source, a fixed one and
    one that changes in time; the compiled kernels go to the per-user cache (printed), where
    every later run loads them.
    """
    from grainflow.kernels import cache_dir
    from grainflow.warmup import warm_all

    def case(label: str, seconds: float) -> None:
        click.echo(f"  {label}: {seconds:.1f} s")

    total = warm_all(every_stencil=every, on_case=case)
    click.echo(f"compiled (or loaded) the kernels in {total:.1f} s; cache: {cache_dir()}")


main.add_command(convergence)
main.add_command(study)
main.add_command(export)


def entry() -> None:
    """The ``grainflow`` program (and ``python -m grainflow.cli``): :func:`main`, then an exit
    that does not tear the interpreter down.

    When a command has finished, its files are written and closed; what is left of the process
    is numba's, xarray's and dask's modules, which the interpreter would take apart one object
    at a time: about 0.5 s on a slow 2-core machine, a quarter of a short run
    (docs/performance.md). So the exit handlers run (``atexit``, which closes logging, the
    ``weakref.finalize`` objects and temporary folders), the output streams are flushed, and
    the process ends with the command's status. The ordinary exit is taken when a thread that
    the interpreter would wait for is still running, and for a status that is a message.
    """
    try:
        main()
        code: Any = 0
    except SystemExit as exc:
        code = exc.code
    if code is None:
        code = 0
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    if not isinstance(code, int) or others:
        raise SystemExit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (grainflow run ... | head), a closed stream
            pass
    os._exit(code)
