"""What the commands of the command line share: one-line errors and exit codes, checks of the
output paths before anything runs, options, the progress output, and running one scenario with
it (:func:`run_and_write`)."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

import click

if TYPE_CHECKING:
    from grainflow.errors import SimulationError


def fail(message: str, code: int = 2) -> NoReturn:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


def exit_code(exc: SimulationError) -> int:
    """``128 + signal`` for a run a signal interrupted (130 for Ctrl-C, 143 for SIGTERM), else 1."""
    return 1 if exc.signal is None else 128 + int(exc.signal)


#: Figure files matplotlib writes, and result files grainflow writes, by suffix.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")
RESULT_SUFFIXES = (".nc", ".zarr")
ANIMATION_SUFFIXES = (".gif", ".mp4")

_F = TypeVar("_F", bound=Callable[..., Any])


def one_line_os_errors(command: _F) -> _F:
    """Turn a file that cannot be written (or read), or memory that runs out, into one line
    and exit status 1."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from grainflow.errors import one_line

        try:
            return command(*args, **kwargs)
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            fail(f"cannot write {where}{exc.strerror or one_line(exc)}", code=1)
        except MemoryError:
            fail("out of memory", code=1)

    return wrapper  # type: ignore[return-value]


#: ``--overwrite`` for every command that writes results.
overwrite_option = click.option(
    "--overwrite", is_flag=True,
    help="Replace results that exist already (a .nc only by a complete one, a .zarr store once "
         "the new run has its first frame).",
)


#: ``--no-compress`` for every command that writes results.
compress_option = click.option(
    "--no-compress", "no_compress", is_flag=True,
    help="Write results uncompressed (default: netCDF with zlib level 4, chunked by frame; "
         "Zarr with its default compressor).",
)


def refuse_existing(paths: list[Path], overwrite: bool, resume: bool = False) -> None:
    """Refuse, before anything runs, results that exist and may not be replaced."""
    from grainflow.errors import ScenarioError
    from grainflow.run.outputs import refuse_existing

    try:
        for path in paths:
            refuse_existing(path, resume=resume, overwrite=overwrite)
    except ScenarioError as exc:
        fail(str(exc).replace(" (overwrite=True in Python)", ""))


def check_folder(folder: Path, what: str) -> None:
    """Make sure ``folder`` can be created and a file written in it, leaving nothing behind
    (the writers create their folders when they write)."""
    import tempfile

    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        fail(f"{what}: cannot write in the folder {folder} ({exc.strerror or exc})")
    finally:
        for p in missing:  # deepest first
            try:
                p.rmdir()
            except OSError:
                pass


def check_output(path: Path | None, option: str, suffixes: tuple[str, ...], kind: str) -> None:
    """Refuse, before anything runs, an output file of the wrong kind or in a folder that
    cannot be written."""
    if path is None:
        return
    if path.suffix.lower() not in suffixes:
        listed = ", ".join(suffixes[:-1]) + f" or {suffixes[-1]}" if len(suffixes) > 1 \
            else suffixes[0]
        fail(f"{option} {path}: {kind} are written as {listed}")
    check_folder(path.parent, f"{option} {path}")


def at_least_one(option: str) -> Callable[[click.Context, click.Parameter, int | None],
                                           int | None]:
    """A click callback refusing a count below 1 in one line (not click's usage block)."""

    def check(ctx: click.Context, param: click.Parameter, value: int | None) -> int | None:
        if value is not None and value < 1:
            fail(f"{option} {value}: give a whole number >= 1")
        return value

    return check


def parse_set(items: tuple[str, ...]) -> dict[str, Any]:
    """The ``--set`` overrides (:func:`grainflow.scenarios.scenario.parse_overrides`)."""
    from grainflow.errors import ScenarioError
    from grainflow.scenarios.scenario import parse_overrides

    try:
        return parse_overrides(items)
    except ScenarioError as exc:
        fail(str(exc))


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
        fail(str(exc))


class Progress:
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


def set_threads(ctx: click.Context, param: click.Parameter, value: int | None) -> None:
    from grainflow import threads

    at_least_one("--threads")(ctx, param, value)
    if value is not None:
        threads.request(value)


#: ``--threads N`` for every command that runs a simulation (default: chosen automatically).
threads_option = click.option(
    "--threads", type=int, default=None, expose_value=False,
    callback=set_threads, metavar="N",
    help="Threads for the parallel kernels (default: from the cores and the grid size, "
         "or GRAINFLOW_THREADS).",
)


def run_and_write(scenario: Any, out: Path | None, quiet: bool, label: str,
                  resume: bool = False, overwrite: bool = False, compress: bool = True) -> Any:
    """Run a scenario with progress output; write the result to ``out`` (the frames of a run
    that fails to ``NAME.partial.nc`` beside a ``.nc``), compressed unless ``compress`` is
    false, with the command line as its ``history``.

    A ``.zarr`` ``out`` is written frame by frame, with checkpoints; ``resume`` continues it.
    """
    import math

    from grainflow import cf, threads
    from grainflow.errors import ScenarioError, SimulationError
    from grainflow.run.simulation import simulate

    try:
        threads.apply(math.prod(scenario.grid.shape))
    except ValueError as exc:
        fail(str(exc))
    from grainflow.warmup import announcing, warm

    with announcing(lambda line: None if quiet else click.echo(line, err=True)):
        warm(scenario)
    progress = Progress(scenario.run.t_end, quiet, label)
    try:
        ds = simulate(scenario, on_frame=progress.frame, on_progress=progress.step, out=out,
                      resume=resume, overwrite=overwrite, compress=compress,
                      history=cf.command_line())
    except ScenarioError as exc:
        progress.close()
        fail(str(exc).replace(" (overwrite=True in Python)", ""))
    except SimulationError as exc:
        progress.close()
        kept = ""
        if exc.written is not None and exc.partial is not None \
                and exc.partial.sizes.get("time", 0):
            kept = f"; {exc.partial.sizes['time']} saved frames kept in {exc.written}"
        fail(f"{label}: {exc}{kept}", code=exit_code(exc))
    progress.close()
    return ds


def print_summary(ds: Any, out: Path | None) -> None:
    """The few lines ``grainflow run`` prints at the end
    (:func:`grainflow.diagnostics.summary_lines`)."""
    from grainflow.diagnostics import summary_lines

    for line in summary_lines(ds):
        click.echo(line)
    if out is not None:
        click.echo(f"  wrote {out}")


def read_result(path: Path) -> Any:
    """The result of a run in ``path`` (a .nc file or a .zarr store); one line and exit 2 for a
    file that is missing, unreadable or not a run's result."""
    from grainflow.errors import ScenarioError, one_line
    from grainflow.io import open_result
    from grainflow.readers import check_result

    if not path.exists():
        fail(f"{path}: no such file or folder")
    try:
        check_result(path)
        ds = open_result(path)
    except ScenarioError as exc:
        fail(str(exc))
    except Exception as exc:  # the netCDF, HDF5 and zarr libraries raise many kinds
        fail(f"{path}: cannot read result ({one_line(exc)})")
    if "u" not in ds.variables:
        kind = " (a sweep index: plot the files of its 'result' variable)" if "status" in ds else ""
        fail(f"{path}: not the result of a run{kind}")
    return ds


def check_animation_path(path: Path | None) -> None:
    """Refuse an animation file name we cannot write, before anything runs."""
    check_output(path, "--animate", ANIMATION_SUFFIXES, "animations")


def write_figure(results: list[Any], path: Path, title: str) -> list[Path]:
    """The figure of ``results`` (:func:`grainflow.many.workflows.result_figures`)."""
    from grainflow.many.workflows import result_figures

    return result_figures(results, path, title)


def write_animation(ds: Any, path: Path, title: str, playback: Any = None) -> Path:
    """An animation of every saved frame of ``ds`` (:func:`grainflow.many.workflows.animation`)
    at the rate and size of ``playback``; one line and exit 2 for a format this machine cannot
    write."""
    from grainflow.many.workflows import animation

    try:
        return animation(ds, path, title, playback)
    except ValueError as exc:
        fail(str(exc))


def _check_fps(ctx: click.Context, param: click.Parameter, value: str | None) -> float | None:
    from grainflow.playback import check_fps

    if value is None:
        return None
    try:
        rate = float(value)
    except ValueError:
        fail(f"--fps {value!r}: give a number of frames per second, e.g. --fps 12")
    try:
        return check_fps(rate, "--fps")
    except ValueError as exc:
        fail(str(exc))


def _check_size(ctx: click.Context, param: click.Parameter, value: str | None
                ) -> tuple[int, int] | None:
    from grainflow.playback import parse_size

    try:
        return None if value is None else parse_size(value, "--size")
    except ValueError as exc:
        fail(str(exc))


def animation_options(command: _F) -> _F:
    """``--fps`` and ``--size`` for every command that writes animations (they take the place
    of the scenario's ``[run]`` keys ``fps`` and ``size``)."""
    command = click.option(
        "--size", callback=_check_size, metavar="WxH",
        help="Size of the animation in pixels, e.g. 960x600 (default: [run] size, or 800x600 "
             "in 1-D and 1000x640 in 2-D).")(command)
    return click.option(
        "--fps", callback=_check_fps, metavar="RATE",
        help="Frames per second of the animation, 0.1-50 (default: [run] fps, or chosen so "
             "that every saved frame is shown and the animation lasts at least 3 s).")(command)


def playback(fps: float | None, size: tuple[int, int] | None, run: Any = None,
             scenario_text: str | None = None) -> Any:
    """The :class:`grainflow.playback.Playback` of ``--fps`` and ``--size``, the unset ones taken
    from a scenario's ``[run]`` section (``run``) or a result's scenario text."""
    from grainflow.playback import Playback

    chosen = Playback(fps, size)
    if run is not None:
        return chosen.with_defaults(run.fps, run.size)
    if scenario_text:
        return chosen.with_scenario_text(scenario_text)
    return chosen


def study_options(command: Any) -> Any:
    """The options every study shares: where its runs go and how much it prints."""
    command = click.option("--workers", type=int, metavar="N",
                           callback=at_least_one("--workers"),
                           help="Run on a local Dask cluster of N worker processes.")(command)
    command = click.option("--scheduler", metavar="ADDRESS",
                           help="Send the runs to this Dask scheduler, e.g. tcp://host:8786 "
                                "(default: run them here, one after the other).")(command)
    command = click.option("--quiet", "-q", is_flag=True,
                           help="No line per finished run.")(command)
    return one_line_os_errors(command)


def runner(quiet: bool, overwrite: bool, compress: bool = True
           ) -> Callable[[Any, Path | None, str], Any]:
    """:func:`run_and_write` as the ``run`` of :func:`grainflow.many.workflows.run_models`."""
    def run(scenario: Any, path: Path | None, label: str) -> Any:
        return run_and_write(scenario, path, quiet, label, overwrite=overwrite,
                             compress=compress)

    return run


def guarded(figures: Callable[..., Iterable[Path]], *args: Any) -> Iterator[Path]:
    """The files ``figures(*args)`` writes; one line and exit 2 for a format this machine
    cannot write."""
    try:
        yield from figures(*args)
    except ValueError as exc:
        fail(str(exc))
