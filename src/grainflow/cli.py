"""The ``grainflow`` command line: a thin layer over the Python API.

Every command turns bad input into one line on stderr and a non-zero exit status (2 for a bad
scenario or argument, 1 for a run that could not finish, 128 + the signal for a run a signal
interrupted: 130 for Ctrl-C, 143 for SIGTERM); heavy libraries are imported inside
the commands so that ``grainflow --help`` is fast. Notices (a large grid, a long run, what a
``--resume`` found) are printed on stderr as they come (:func:`grainflow.limits.notify`).
"""

from __future__ import annotations

import functools
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import click

from grainflow import __version__

if TYPE_CHECKING:
    from grainflow.errors import SimulationError


def _fail(message: str, code: int = 2) -> NoReturn:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def _exit_code(exc: SimulationError) -> int:
    """``128 + signal`` for a run a signal interrupted (130 for Ctrl-C, 143 for SIGTERM), else 1."""
    return 1 if exc.signal is None else 128 + int(exc.signal)


#: Figure files matplotlib writes, and result files grainflow writes, by suffix.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
RESULT_SUFFIXES = (".nc", ".zarr")
ANIMATION_SUFFIXES = (".gif", ".mp4")

_F = TypeVar("_F", bound=Callable[..., Any])


def _one_line_os_errors(command: _F) -> _F:
    """Turn a file that cannot be written (or read), or memory that runs out, into one line
    and exit status 1."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from grainflow.errors import one_line

        try:
            return command(*args, **kwargs)
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            _fail(f"cannot write {where}{exc.strerror or one_line(exc)}", code=1)
        except MemoryError:
            _fail("out of memory", code=1)

    return wrapper  # type: ignore[return-value]


#: ``--overwrite`` for every command that writes results.
overwrite_option = click.option(
    "--overwrite", is_flag=True,
    help="Replace results that exist already (a .nc only by a complete one, a .zarr store once "
         "the new run has its first frame).",
)


def _refuse_existing(paths: list[Path], overwrite: bool, resume: bool = False) -> None:
    """Refuse, before anything runs, results that exist and may not be replaced."""
    from grainflow.errors import ScenarioError
    from grainflow.run.outputs import refuse_existing

    try:
        for path in paths:
            refuse_existing(path, resume=resume, overwrite=overwrite)
    except ScenarioError as exc:
        _fail(str(exc).replace(" (overwrite=True in Python)", ""))


def _check_folder(folder: Path, what: str) -> None:
    """Make sure ``folder`` can be created and a file written in it, leaving nothing behind
    (the writers create their folders when they write)."""
    import tempfile

    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        _fail(f"{what}: cannot write in the folder {folder} ({exc.strerror or exc})")
    finally:
        for p in missing:  # deepest first
            try:
                p.rmdir()
            except OSError:
                pass


def _check_output(path: Path | None, option: str, suffixes: tuple[str, ...], kind: str) -> None:
    """Refuse, before anything runs, an output file of the wrong kind or in a folder that
    cannot be written."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        listed = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 \
            else suffixes[0]
        _fail(f"{option} {path}: {kind} are written as {listed}")
    _check_folder(path.parent, f"{option} {path}")


def _at_least_one(option: str) -> Callable[[click.Context, click.Parameter, int | None],
                                           int | None]:
    """A click callback refusing a count below 1 in one line (not click's usage block)."""

    def check(ctx: click.Context, param: click.Parameter, value: int | None) -> int | None:
        if value is not None and value < 1:
            _fail(f"{option} {value}: give a whole number >= 1")
        return value

    return check


def _parse_set(items: tuple[str, ...]) -> dict[str, Any]:
    import tomllib

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or "." not in key:
            _fail(f"--set {item!r}: use section.key=value, e.g. --set model.beta=2")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except (tomllib.TOMLDecodeError, RecursionError):
            value = text
        if isinstance(value, str) and value.lower().endswith((".npy", ".nc", ".png")):
            value = str(Path(value).expanduser().absolute())  # a file named here: from here
        out[key.strip()] = value
    return out


def load_scenario(target: str, overrides: dict[str, Any] | None = None) -> Any:
    """A scenario from a file path or a shipped example's name."""
    from grainflow.errors import ScenarioError
    from grainflow.examples import example_path
    from grainflow.scenarios import Scenario

    try:
        path = Path(target)
        if not path.exists() and not target.endswith(".toml"):
            path = example_path(target)
        scenario = Scenario.from_toml(path)
        if overrides:
            scenario = scenario.with_overrides(overrides)
        return scenario
    except ScenarioError as exc:
        _fail(str(exc))


class _Progress:
    """A progress bar on a terminal; one log line per saved frame elsewhere."""

    def __init__(self, t_end: float, quiet: bool, label: str) -> None:
        self.quiet = quiet
        self.bar = None
        self.label = label
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=t_end, unit="T", desc=label, leave=False,
                            bar_format="{desc} {percentage:3.0f}%|{bar}| t={n:.4g}/{total:.4g} "
                                       "[{elapsed}<{remaining}] {postfix}")

    def step(self, state: Any) -> None:
        if self.bar is not None:
            self.bar.update(state.t - self.bar.n)
            self.bar.set_postfix_str(
                f"dt={state.dt:.2e} steps={state.steps} rejected={state.rejected}", refresh=False
            )

    def frame(self, t: float, d: dict[str, float]) -> None:
        if self.bar is None and not self.quiet:
            click.echo(
                f"{self.label} t={t:.6g} mass={d['mass']:.6g} max(u+v)={d['max_height']:.6g} "
                f"max slope={d['max_slope']:.6g} steps={int(d['steps'])}",
                err=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _set_threads(ctx: click.Context, param: click.Parameter, value: int | None) -> None:
    from grainflow import threads

    _at_least_one("--threads")(ctx, param, value)
    if value is not None:
        threads.request(value)


#: ``--threads N`` for every command that runs a simulation (default: chosen automatically).
threads_option = click.option(
    "--threads", type=int, default=None, expose_value=False,
    callback=_set_threads, metavar="N",
    help="Threads for the parallel kernels (default: from the cores and the grid size, "
         "or GRAINFLOW_THREADS).",
)


def run_and_write(scenario: Any, out: Path | None, quiet: bool, label: str,
                  resume: bool = False, overwrite: bool = False) -> Any:
    """Run a scenario with progress output; write the result to ``out`` (the frames of a run
    that fails to ``NAME.partial.nc`` beside a ``.nc``).

    A ``.zarr`` ``out`` is written frame by frame, with checkpoints; ``resume`` continues it.
    """
    import math

    from grainflow import threads
    from grainflow.errors import ScenarioError, SimulationError
    from grainflow.run.simulation import simulate

    try:
        threads.apply(math.prod(scenario.grid.shape))
    except ValueError as exc:
        _fail(str(exc))
    from grainflow.warmup import announcing, warm

    with announcing(lambda line: None if quiet else click.echo(line, err=True)):
        warm(scenario)
    progress = _Progress(scenario.run.t_end, quiet, label)
    try:
        ds = simulate(scenario, on_frame=progress.frame, on_progress=progress.step, out=out,
                      resume=resume, overwrite=overwrite)
    except ScenarioError as exc:
        progress.close()
        _fail(str(exc).replace(" (overwrite=True in Python)", ""))
    except SimulationError as exc:
        progress.close()
        kept = ""
        if exc.written is not None and exc.partial is not None \
                and exc.partial.sizes.get("time", 0):
            kept = f"; {exc.partial.sizes['time']} saved frames kept in {exc.written}"
        _fail(f"{label}: {exc}{kept}", code=_exit_code(exc))
    progress.close()
    return ds


def print_summary(ds: Any, out: Path | None) -> None:
    """The few lines ``grainflow run`` prints at the end."""
    from grainflow.diagnostics import property_report, summary

    s = summary(ds)
    props = property_report(ds)
    if ds.attrs["static"]:
        state = f"static state reached at t={s['static_time']:.6g} (frames to t={s['t']:.6g})"
    else:
        state = f"{s['status']} at t={s['t']:.6g}"
    click.echo(f"{s['model']}: {state}; "
               f"{s['steps']} steps ({s['rejected_steps']} rejected), {s['wall_seconds']:.2f} s")
    click.echo(f"  mass change {s['mass_change']:+.6g} (inflow {s['inflow']:.6g}, "
               f"outflow {s['outflow']:.6g})")
    created = "created" if s["ledger_final"] >= 0 else "destroyed"
    click.echo(f"  mass ledger: {abs(s['ledger_final']):.3g} {created} by the scheme "
               f"(mass - mass(0) - inflow + outflow = {s['ledger_final']:+.3g} at the end, "
               f"largest |.| {s['ledger_error']:.3g})")
    click.echo(f"  max(u+v) rose by {s['overshoot']:.6g}; max slope {s['max_slope']:.6g} "
               f"(alpha={ds.attrs['alpha']:g})")
    words = {True: "ok", False: "VIOLATED", None: "n/a (a source pours)"}
    click.echo("  properties: " + ", ".join(f"{k} {words[v]}" for k, v in props.items()))
    if out is not None:
        click.echo(f"  wrote {out}")


def _check_animation_path(path: Path | None) -> None:
    """Refuse an animation file name we cannot write, before anything runs."""
    _check_output(path, "--animate", ANIMATION_SUFFIXES, "animations")


def write_figure(results: list[Any], path: Path, title: str) -> list[Path]:
    """The figure of ``results``: profiles in 1-D; shaded maps of u and v in 2-D (one figure
    per result, ``NAME-MODEL.png`` when there are several)."""
    from grainflow.plotting2d import is_2d, plot_maps

    if not any(is_2d(ds) for ds in results):
        from grainflow.plotting import plot_profiles

        return [plot_profiles(results, path, title=title)]
    if len(results) == 1:
        return [plot_maps(results[0], path, title=title)]
    return [
        plot_maps(ds, path.with_name(f"{path.stem}-{ds.attrs.get('model', k)}{path.suffix}"),
                  title=title)
        for k, ds in enumerate(results)
    ]


def write_animation(ds: Any, path: Path, title: str) -> Path:
    """An animation of every saved frame of ``ds`` (2-D maps, or 1-D profiles)."""
    from grainflow.plotting2d import animate_maps, is_2d

    try:
        if is_2d(ds):
            return animate_maps(ds, path, title=title)
        from grainflow import plotting

        return plotting.animate(ds, path, title=title)  # type: ignore[attr-defined, no-any-return]
    except ValueError as exc:
        _fail(str(exc))


def study_options(command: Any) -> Any:
    """The options every study shares: where its runs go and how much it prints."""
    command = click.option("--workers", type=int, metavar="N",
                           callback=_at_least_one("--workers"),
                           help="Run on a local Dask cluster of N worker processes.")(command)
    command = click.option("--scheduler", metavar="ADDRESS",
                           help="Send the runs to this Dask scheduler, e.g. tcp://host:8786 "
                                "(default: run them here, one after the other).")(command)
    command = click.option("--quiet", "-q", is_flag=True,
                           help="No line per finished run.")(command)
    return _one_line_os_errors(command)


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
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@threads_option
@_one_line_os_errors
def run(scenario: str, model: str | None, out: Path | None, resume: bool, sets: tuple[str, ...],
        plot: Path | None, animate: Path | None, quiet: bool, overwrite: bool) -> None:
    """Run SCENARIO (a .toml file or an example's name) and print a summary.

    With --out DIR.zarr, every saved frame is appended as it is made (readable while the run
    goes on) and the run's state is checkpointed every [run] checkpoint_every seconds and at
    Ctrl-C; run the same command with --resume to continue it. --resume on a store with no
    checkpoint says so on stderr and starts a new run (or, if the store holds a finished run,
    keeps it). An existing result is replaced only with --overwrite.
    """
    overrides = _parse_set(sets)
    if model:
        overrides["model.name"] = model
    if resume and (out is None or out.suffix.lower() != ".zarr"):
        _fail("--resume needs --out DIR.zarr (the store of the run to continue)")
    sc = load_scenario(scenario, overrides)
    _check_output(out, "--out", RESULT_SUFFIXES, "results")
    _check_output(plot, "--plot", FIGURE_SUFFIXES, "figures")
    _check_animation_path(animate)
    if out is not None:
        _refuse_existing([out], overwrite, resume)
    ds = run_and_write(sc, out, quiet, sc.model, resume=resume, overwrite=overwrite)
    if plot is not None:
        write_figure([ds], plot, title=sc.name)
    if animate is not None:
        write_animation(ds, animate, title=sc.name)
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
    overrides = _parse_set(sets)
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
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@threads_option
@_one_line_os_errors
def example(name: str | None, list_: bool, models_: str | None, out: Path, quiet: bool,
            overwrite: bool) -> None:
    """Run the shipped example NAME with its own defaults (or --list them)."""
    from grainflow.examples import list_examples

    if list_ or name is None:
        for key, text in list_examples().items():
            click.echo(f"{key:20s} {text}")
        return
    from grainflow.compare import parse_models
    from grainflow.errors import ScenarioError

    sc = load_scenario(name) if not name.endswith(".toml") else _fail("give an example's name")
    try:
        names = parse_models(models_ or sc.model, option="--model")
    except ScenarioError as exc:
        _fail(str(exc))
    # every model's scenario is valid before anything runs or is written
    scenarios = {m: load_scenario(name, {"model.name": m}) for m in names}
    _check_folder(out, f"--out {out}")
    _refuse_existing([out / f"{name}-{m}.nc" for m in names], overwrite)
    from grainflow.plotting import animation_formats, plot_paper_figure
    from grainflow.plotting2d import is_2d

    title = sc.data.get("meta", {}).get("title", sc.name)
    results = []
    for m in names:
        scm = scenarios[m]
        path = out / f"{name}-{m}.nc"
        ds = run_and_write(scm, path, quiet, m, overwrite=overwrite)
        print_summary(ds, path)
        results.append(ds)
        # per model: the paper's layout (1-D) and an animation of the whole run
        if not is_2d(ds):
            paper = plot_paper_figure(ds, out / f"{name}-{m}-paper.png", title=title)
            click.echo(f"  wrote {paper}")
        for fmt in animation_formats():
            click.echo(f"  wrote {write_animation(ds, out / f'{name}-{m}.{fmt}', title)}")
    fig = out / f"{name}.png"
    for written in write_figure(results, fig, title=sc.name):
        click.echo(f"wrote {written}")
    if not any(is_2d(ds) for ds in results):
        from grainflow.plotting import plot_growth

        click.echo(f"wrote {plot_growth(results, out / f'{name}-growth.png', title=title)}")


@main.command()
@click.argument("result", type=click.Path(path_type=Path))
@click.option("--out", "-o", type=click.Path(path_type=Path),
              help="Figure file (.png, .pdf, .svg or .jpg; default: RESULT with .png).")
@click.option("--animate", type=click.Path(path_type=Path),
              help="Also write an animation of every saved frame (.gif, or .mp4 with ffmpeg).")
@_one_line_os_errors
def plot(result: Path, out: Path | None, animate: Path | None) -> None:
    """Plot a result file written by 'grainflow run'."""
    from grainflow.errors import ScenarioError, one_line
    from grainflow.io import open_result
    from grainflow.readers import check_result

    if not result.exists():
        _fail(f"{result}: no such file or folder")
    _check_output(out or result.with_suffix(".png"), "--out", FIGURE_SUFFIXES, "figures")
    _check_animation_path(animate)
    try:
        check_result(result)
        ds = open_result(result)
    except ScenarioError as exc:
        _fail(str(exc))
    except Exception as exc:  # the netCDF, HDF5 and zarr libraries raise many kinds
        _fail(f"{result}: cannot read result ({one_line(exc)})")
    if "u" not in ds.variables:
        kind = " (a sweep index: plot the files of its 'result' variable)" if "status" in ds else ""
        _fail(f"{result}: not the result of a run{kind}")
    out = out or result.with_suffix(".png")
    for written in write_figure([ds], out, title=result.stem):
        click.echo(f"wrote {written}")
    if animate is not None:
        click.echo(f"wrote {write_animation(ds, animate, title=result.stem)}")


@main.command()
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("grainflow-demo"),
              show_default=True, help="Output folder.")
@click.option("--quiet", "-q", is_flag=True, help="No progress output.")
@overwrite_option
@_one_line_os_errors
def demo(out: Path, quiet: bool, overwrite: bool) -> None:
    """Run the demonstration: a pile growing under a conveyor, with both discrete models."""
    from grainflow.plotting import plot_profiles

    _check_folder(out, f"--out {out}")
    names = ("discrete-conservative", "discrete")
    _refuse_existing([out / f"conveyor-{m}.nc" for m in names], overwrite)
    results = []
    for m in names:
        sc = load_scenario("conveyor", {"model.name": m})
        path = out / f"conveyor-{m}.nc"
        ds = run_and_write(sc, path, quiet, m, overwrite=overwrite)
        print_summary(ds, path)
        results.append(ds)
    fig = out / "conveyor.png"
    plot_profiles(results, fig, title="A pile under a conveyor: mass-conserving variant and the "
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
@threads_option
@_one_line_os_errors
def compare(scenario: str, models_: str, out: Path, sets: tuple[str, ...], quiet: bool,
            overwrite: bool) -> None:
    """Run several models on SCENARIO (a .toml file or an example's name) and compare them."""
    from grainflow.compare import (
        check_runnable,
        comparison_rows,
        figure_path,
        parse_models,
        plot_comparison,
    )
    from grainflow.compare import result_path as _result_path
    from grainflow.errors import ScenarioError

    try:
        names = parse_models(models_)
    except ScenarioError as exc:
        _fail(str(exc))
    overrides = _parse_set(sets)
    base = load_scenario(scenario, overrides)
    scenarios = {m: load_scenario(scenario, {**overrides, "model.name": m}) for m in names}
    try:
        check_runnable(scenarios)
    except ScenarioError as exc:
        _fail(str(exc))
    _check_folder(out, f"--out {out}")
    _refuse_existing([_result_path(out, base.name, m) for m in scenarios], overwrite)
    results = {}
    for m, sc in scenarios.items():
        path = _result_path(out, base.name, m)
        ds = run_and_write(sc, path, quiet, m, overwrite=overwrite)
        print_summary(ds, path)
        results[m] = ds
    for line in comparison_rows(results):
        click.echo(line)
    fig = plot_comparison(results, figure_path(out, base.name),
                          title=str(base.data.get("meta", {}).get("title", base.name)))
    click.echo(f"wrote {fig}")


@main.command()
@click.argument("sweep_file", metavar="SWEEP.toml")
@click.option("--out", "-o", type=click.Path(path_type=Path), required=True,
              help="Output folder: runs/<name>.nc for each run and the index sweep.nc.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Dask scheduler to send the runs to, e.g. tcp://host:8786 (default: a local "
                   "cluster of worker processes; 'inline': this process, one run after another).")
@click.option("--workers", type=int, metavar="N", callback=_at_least_one("--workers"),
              help="Worker processes of the local cluster (default: the cores, at most one per "
                   "run).")
@click.option("--quiet", "-q", is_flag=True, help="No line per finished run.")
@_one_line_os_errors
def sweep(sweep_file: str, out: Path, scheduler: str | None, workers: int | None,
          quiet: bool) -> None:
    """Run a base scenario over a grid of parameters (a sweep file) as Dask tasks.

    The sweep file names the base scenario and the keys to vary:
    base = "pile.toml" and a [vary] table such as "model.beta" = [0.5, 1, 2]. Runs whose
    result already exists in --out are not run again, so an interrupted sweep resumes.
    """
    from grainflow.errors import ScenarioError, SimulationError
    from grainflow.sweeps import Sweep, run_sweep

    if scheduler is not None and workers is not None:
        _fail("--workers sets the size of the local cluster; it cannot be used with --scheduler")
    try:
        spec = Sweep.from_toml(sweep_file)
    except ScenarioError as exc:
        _fail(str(exc))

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
        index = run_sweep(spec, out, scheduler=scheduler, workers=workers, on_result=report)
    except ScenarioError as exc:
        _fail(str(exc))
    except SimulationError as exc:
        _fail(f"{exc}; finished runs are kept in {out} (run again to resume)",
              _exit_code(exc))
    except KeyboardInterrupt:
        _fail(f"sweep interrupted; finished runs are kept in {out} (run again to resume)",
              128 + signal.SIGINT)
    statuses = [str(v) for v in index["status"].values.ravel()]
    counts = {k: statuses.count(k) for k in dict.fromkeys(statuses)}
    click.echo(f"{len(statuses)} runs: " + ", ".join(f"{n} {k}" for k, n in counts.items()))
    click.echo(f"  wrote {out / 'sweep.nc'}")
    bad = sum(counts.get(k, 0) for k in ("failed", "invalid", "error", "interrupted", "not run"))
    if bad:
        _fail(f"{bad} of {len(statuses)} runs did not finish; see 'status' and 'error' in "
              f"{out / 'sweep.nc'}", code=1)



def _parse_numbers(text: str, option: str, kind: type = float) -> list[Any]:
    """``"50,100,200"`` as a list of numbers; one line and exit 2 if it is not one."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        values = [kind(t) for t in items]
    except ValueError:
        what = "integers" if kind is int else "numbers"
        _fail(f"{option} {text!r}: give comma-separated {what}, e.g. {option} "
              + ("50,100,200" if kind is int else "0.25,0.5,1"))
    if not values:
        _fail(f"{option}: give at least one value")
    return values


def _study_progress(quiet: bool) -> Any:
    def done(k: int, sc: Any, ds: Any) -> None:
        if not quiet:
            click.echo(f"  {sc.model} n={sc.grid.n} beta={sc.params.beta:g} cfl={sc.run.cfl:g}: "
                       f"{ds.attrs['status']}"
                       f" at t={float(ds['time'].values[-1]):.6g}, {ds.attrs['steps']} steps,"
                       f" {ds.attrs['wall_seconds']:.2f} s", err=True)
    return done


def _run_study(fn: Any, *args: Any, **kwargs: Any) -> Any:
    from grainflow.errors import ScenarioError, SimulationError

    try:
        return fn(*args, **kwargs)
    except ScenarioError as exc:
        _fail(str(exc))
    except SimulationError as exc:
        _fail(str(exc), code=_exit_code(exc))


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


@main.command()
@click.argument("scenario")
@click.option("--n", "ns", default=None, metavar="N1,N2,...",
              help="Meshes (numbers of intervals), increasing; doubling gives log2 rates "
                   "[default: 50,100,200,400,800; with --cfl, the one mesh of that series, "
                   "default the scenario's].")
@click.option("--cfl", "cfls", default=None, metavar="C1,C2,...",
              help="A series in the time step instead: decreasing [run] cfl values on one "
                   "mesh, e.g. 0.9,0.45,0.225.")
@click.option("--reference", type=float, metavar="N|CFL",
              help="Compare every member with this finer mesh n (or smaller cfl) as well "
                   "(default: the finest member of the series).")
@click.option("--model", "-m", "models_", metavar="M[,M2...]",
              help="Model(s) to study (default: the scenario's); 'all' for every registered "
                   "one of discrete, discrete-conservative, hk, modified.")
@click.option("--at", "at", type=float, help="Compare at this time T (default: t_end).")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder for the CSV table and the figure.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set model.beta=2 (repeatable).")
@study_options
def convergence(scenario: str, ns: str | None, cfls: str | None, reference: float | None,
                models_: str | None, at: float | None, out: Path, sets: tuple[str, ...],
                quiet: bool, scheduler: str | None, workers: int | None) -> None:
    """Convergence (Section 6): run SCENARIO on a series of meshes (or of steps) and compare.

    Prints, and writes to OUT/convergence-NAME.csv, the sup-norm and L1 differences of u and
    v at time T between consecutive members of the series (the finer interpolated to the
    coarser) and against the reference (the finest member, or --reference), with the
    observed rates; OUT/convergence-NAME.png plots them. With --cfl the series is in the time
    step on one mesh (OUT/convergence-NAME-cfl.csv, .png).
    """
    from grainflow import studies

    meshes = _parse_numbers(ns, "--n", int) if ns is not None else None
    steps = _parse_numbers(cfls, "--cfl", float) if cfls is not None else None
    if steps is None and meshes is None:
        meshes = [50, 100, 200, 400, 800]
    sc = load_scenario(scenario, _parse_set(sets))
    if models_ == "all":
        names = studies.available_models()
    else:
        names = [m.strip() for m in (models_ or sc.model).split(",") if m.strip()]
    if getattr(sc.grid, "ndim", 1) != 1:
        _fail(f"{sc.origin}: the convergence study is for 1-D scenarios; this table is "
              f"{sc.grid.ndim}-D")
    _check_folder(out, f"--out {out}")
    results = []
    for m in names:
        st = _run_study(studies.convergence, sc, meshes, model=m, at=at, reference=reference,
                        cfls=steps, on_done=_study_progress(quiet), scheduler=scheduler,
                        workers=workers)
        click.echo(st.table())
        results.append(st)
    stem = f"convergence-{sc.name}" + ("-cfl" if steps is not None else "")
    csv_path = studies.write_csv([r for st in results for r in st.records()], out / f"{stem}.csv")
    fig = studies.plot_convergence(results, out / f"{stem}.png")
    click.echo(f"wrote {csv_path}")
    click.echo(f"wrote {fig}")


@main.group()
def study() -> None:
    """Studies of the paper's claims that take many runs."""


@study.command("mass-vs-beta")
@click.argument("scenario")
@click.option("--beta", "betas", default="0.25,0.5,1,2,4", show_default=True,
              metavar="B1,B2,...", help="Values of beta.")
@click.option("--models", "-m", "models_", metavar="A,B,...",
              help="Models to compare (default: the registered ones of discrete, "
                   "discrete-conservative, hk, modified).")
@click.option("--n", "ns", default=None, metavar="N1,N2,...",
              help="Meshes to run every beta on, e.g. 100,200,400,800: does the mass defect "
                   "vanish as dx -> 0? (default: the scenario's mesh).")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder for the CSV table and the figure.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set run.t_end=2 (repeatable).")
@study_options
def mass_vs_beta(scenario: str, betas: str, models_: str | None, ns: str | None, out: Path,
                 sets: tuple[str, ...], quiet: bool, scheduler: str | None,
                 workers: int | None) -> None:
    """Mass versus beta (closing remark of Section 7): the corrected mass change per model.

    For each mesh and beta, prints and writes to OUT/mass-vs-beta-NAME.csv (with a column n)
    the relative change of the total mass at the end, corrected for source input and edge
    outflow; plots it in OUT/mass-vs-beta-NAME.png.
    """
    from grainflow import studies

    values = _parse_numbers(betas, "--beta", float)
    meshes = _parse_numbers(ns, "--n", int) if ns is not None else None
    sc = load_scenario(scenario, _parse_set(sets))
    names = [m.strip() for m in models_.split(",")] if models_ else None
    if getattr(sc.grid, "ndim", 1) != 1:
        _fail(f"{sc.origin}: the mass-vs-beta study is for 1-D scenarios; this table is "
              f"{sc.grid.ndim}-D")
    _check_folder(out, f"--out {out}")
    st = _run_study(studies.mass_vs_beta, sc, values, names, on_done=_study_progress(quiet),
                    ns=meshes, scheduler=scheduler, workers=workers)
    click.echo(st.table())
    stem = f"mass-vs-beta-{sc.name}"
    csv_path = studies.write_csv(st.records(), out / f"{stem}.csv")
    fig = studies.plot_mass_vs_beta(st, out / f"{stem}.png")
    click.echo(f"wrote {csv_path}")
    click.echo(f"wrote {fig}")

if __name__ == "__main__":  # pragma: no cover
    main()
