"""The Python API: a :class:`Simulation` you step, and :func:`simulate`, one call that runs a
scenario and gives an :class:`xarray.Dataset`.

``simulate`` is the one entry point the command line, the examples, the sweeps and the studies
share. With ``out`` it also writes the result: a ``.nc`` file once the run ends (atomically;
the frames of a run that fails or is interrupted go to ``NAME.partial.nc`` beside it, so that
``NAME.nc`` only ever holds a complete run), a ``.zarr`` store frame by frame as the run goes,
with a checkpoint of the full stepper state every ``[run] checkpoint_every`` seconds of wall
time and when the run is interrupted (Ctrl-C, SIGTERM), so that ``resume=True`` continues it.
An existing result is replaced only with ``overwrite=True``, one run writes an output at a time
(:mod:`grainflow.run.outputs`), and no frame holding a NaN or an infinity is ever written: the
run stops before it, naming the variable, the node and the value.

A :class:`Simulation` is the same loop in the caller's hands::

    sim = Simulation(scenario, observers=[...])
    while sim.proceed:
        sim.step()

with observers (:mod:`grainflow.run.observers`) for the frames, checkpoints, signals and
progress.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import cf, limits
from grainflow.errors import ScenarioError, SimulationError, one_line
from grainflow.io import FrameRecorder, ZarrWriter, is_zarr, partial_path, write
from grainflow.models import MODELS
from grainflow.run import checkpoint, outputs
from grainflow.run.observers import Checkpoints, FrameOutput, Observer, Progress, SignalStop
from grainflow.run.outputs import checkpoint_path
from grainflow.run.stepping import Control, Outcome, RunState, StepFailure, Stepper
from grainflow.scenarios import Scenario

__all__ = ["Simulation", "checkpoint_path", "prepare", "simulate"]

#: Statuses of a run that has ended (a store with one of them has nothing to resume).
_FINISHED = outputs.FINISHED

#: A rough cost of one step, for the estimate said before a long run: a fixed part and a part
#: per node. Measured on 2 cores (1-D, 100 and 10^6 nodes, 200 steps of each model with a
#: source): 8-59 microseconds a step on 101 nodes, 9-34 nanoseconds a node on 10^6.
_STEP_SECONDS = 50e-6
_NODE_SECONDS = 20e-9
#: A run estimated to take longer than this (seconds) is announced.
_LONG_RUN = 60.0


def prepare(scenario: Scenario) -> tuple[Any, RunState, Control]:
    """Build the model instance, initial state and step control of a scenario."""
    cls = MODELS[scenario.model]
    instance = cls(scenario.params, scenario.grid)
    u, v = scenario.initial_state()
    state = RunState(t=0.0, u=u, v=v, max_bound=float((u + v).max()))
    run = scenario.run
    control = Control(
        save_times=run.save_times,
        cfl=run.cfl,
        dt_max=run.dt,
        max_steps=run.max_steps,
    )
    return instance, state, control


class Simulation:
    """One run of a scenario, stepped by its caller.

    ``while sim.proceed: sim.step()`` runs it to its end, as :meth:`run` does; each
    :meth:`step` makes one stretch of steps of the compiled loop (to the next saved time, at
    most :data:`~grainflow.run.stepping.BURST` steps) and calls the observers between
    stretches (:mod:`grainflow.run.observers`).

    Parameters
    ----------
    scenario
        The scenario to run.
    state
        Continue from this state (a checkpoint's) instead of the scenario's initial one.
    observers
        Called in this order at every saved frame, after every stretch (progress) and before
        every stretch (may the run go on?).
    """

    def __init__(self, scenario: Scenario, *, state: RunState | None = None,
                 observers: Sequence[Observer] = ()) -> None:
        self.scenario = scenario
        self.grid = scenario.grid
        self.model, self.state, self.control = prepare(scenario)
        if state is not None:
            self.state = state
        self.source = scenario.source()
        self.observers = list(observers)
        self.outcome: Outcome | None = None
        self._stepper: Stepper | None = None

    @property
    def proceed(self) -> bool:
        """Whether the run goes on (it has not ended, been stopped or failed)."""
        return self.outcome is None

    def step(self, until: float | None = None) -> Outcome | None:
        """One stretch of steps, ending at ``until`` if it comes first; the outcome once the
        run has ended, else ``None``. A step that cannot be made valid raises
        :class:`~grainflow.run.stepping.StepFailure`."""
        if self.outcome is not None:
            return self.outcome
        if self._stepper is None:
            self._stepper = Stepper(self.model, self.state, self.source, self.grid, self.control)
        self.outcome = self._stepper.stretch(self._frame, self._progress, self._should_stop,
                                             until)
        return self.outcome

    def run(self, until: float | None = None) -> Outcome | None:
        """Step to ``until`` (default: to the end); the outcome once the run has ended."""
        while self.proceed and (until is None or self.state.t < until):
            self.step(until)
        return self.outcome

    def _frame(self, state: RunState) -> None:
        for observer in self.observers:
            observer.frame(self, state)

    def _progress(self, state: RunState) -> None:
        for observer in self.observers:
            observer.progress(self, state)

    def _should_stop(self, state: RunState) -> bool:
        return any(observer.should_stop(self, state) for observer in self.observers)


def simulate(
    scenario: Scenario | str | Path,
    model: str | None = None,
    *,
    on_frame: Callable[[float, dict[str, float]], None] | None = None,
    on_progress: Callable[[RunState], None] | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    checkpoint_every: float | None = None,
    overwrite: bool = False,
    compress: bool = True,
    history: str | None = None,
) -> Any:
    """Run a scenario to its end time (or its static state).

    Parameters
    ----------
    scenario
        A :class:`~grainflow.scenarios.Scenario`, the path of a scenario file, or the name of
        a shipped example (``"conveyor"``, see ``grainflow example --list``).
    model
        Run this registered model instead of the scenario's ``[model] name``.
    on_frame
        Called with ``(t, diagnostics)`` after each saved frame.
    on_progress
        Called with the run state every few steps.
    out
        Where to write the result: ``None`` (keep it in memory only), a ``.nc`` path (written
        atomically when the run ends; the frames of a run that fails or is interrupted go to
        ``NAME.partial.nc`` beside it) or a ``.zarr`` path (each frame appended as it is saved,
        checkpoints of the run beside it, see :func:`checkpoint_path`). While the run goes,
        ``out`` is locked (``NAME.lock`` beside it): a second run writing it is refused.
    resume
        With a ``.zarr`` ``out``: continue from the store's checkpoint. The checkpoint must be
        of the same scenario (only ``run.checkpoint_every``, the animations' ``run.fps`` and
        ``run.size``, ``title`` and ``description`` may differ). Without a checkpoint the run
        starts from the beginning, unless the store holds a finished run, which is then
        returned as it is (a store that holds an unfinished run and no checkpoint is replaced
        only with ``overwrite``).
    checkpoint_every
        Wall-clock seconds between checkpoints (default: the scenario's
        ``[run] checkpoint_every``, 60).
    overwrite
        Replace a result that ``out`` already holds. A netCDF result is replaced only by a
        complete one; a Zarr store only once the new run has made its first frame.
    compress
        Compress ``out``: zlib level 4, chunked by frame, for netCDF; zarr's default
        compressor for Zarr (:mod:`grainflow.cf`). ``False`` writes it uncompressed.
    history
        The command that made the result, for its CF ``history`` attribute (default:
        ``grainflow.simulate('NAME') in`` this process's command line).

    Returns
    -------
    xarray.Dataset
        ``u``, ``v`` on ``(time, x)``; ``mass``, ``max_height``, ``max_slope``, ``inflow``,
        ``outflow``, ``ledger_error``, ``steps`` on ``time``; run attributes. For a ``.zarr``
        output it reads lazily from the store.

    Raises
    ------
    ScenarioError
        If the scenario is invalid, its run cannot fit in memory, ``out`` holds a result and
        ``overwrite`` is false, another run writes ``out``, or a checkpoint is corrupt or does
        not belong to this scenario.
    SimulationError
        If the run cannot continue or is interrupted; ``err.partial`` holds every frame saved
        before it and ``err.written`` where they were written (for a ``.zarr`` output the
        store, which also keeps a checkpoint of an interrupted run).

    Notes
    -----
    A checkpoint is taken between two steps, where the stepper's state is complete (see
    :class:`Simulation`). The stepper is deterministic, so a run resumed from a checkpoint
    ends with the same arrays as a run that was never interrupted, and the store is cut back
    to the frames the checkpoint knows of before the run continues: no frame is lost or saved
    twice. Numba's thread count does not change the 1-D kernels; the 2-D ones share rows
    between threads without reductions across them.
    """
    if not isinstance(scenario, Scenario):
        scenario = _load(scenario)
    if model is not None:  # validated as the scenario's own name, with a suggestion
        scenario = scenario.with_overrides({"model.name": model})
    path = Path(out) if out is not None else None
    zarr_out = path is not None and is_zarr(path)
    if resume and not zarr_out:
        raise ScenarioError(f"resume needs a .zarr output, got {str(path) if path else 'none'}")
    every = float(checkpoint_every if checkpoint_every is not None
                  else scenario.run.checkpoint_every)
    if not every > 0:
        raise ScenarioError(f"checkpoint_every must be > 0, got {every:g}")
    if not zarr_out:  # the frames stay in memory until the end
        limits.check_run(math.prod(scenario.grid.shape), scenario.grid_label,
                         frames_in_memory=len(scenario.run.save_times))
    run = _Run(scenario, path, every, on_frame, on_progress)
    if history is None:
        history = f"grainflow.simulate({scenario.name!r}) in {cf.command_line()}"
    run.compress, run.history = compress, cf.history_line(history)
    if path is None:
        return run.go(None)
    outputs.refuse_existing(path, resume=resume, overwrite=overwrite)
    with outputs.claimed(path):
        # again, now that no other run can race this one
        outputs.refuse_existing(path, resume=resume, overwrite=overwrite, locked=True)
        ckpt = None
        if resume:
            ckpt = outputs.resume_point(path, scenario)
            if ckpt is None and path.exists():
                status = outputs.stored_status(path)
                if status in _FINISHED:
                    limits.notify(f"{path} holds a finished run ({status}): nothing to resume")
                    return _open_lazy(path)
                if not overwrite:
                    raise ScenarioError(
                        f"{path} holds a run that did not finish ({status or 'no status'}) and "
                        "no checkpoint: nothing to resume; start again with --overwrite"
                    )
            if ckpt is None:
                limits.notify(f"no checkpoint in {path}: starting a new run")
        return run.go(ckpt)


class _Run:
    """One run of :func:`simulate`, once its output is claimed: a :class:`Simulation` with the
    observers of its output, and what becomes of its frames when it ends or fails."""

    def __init__(self, scenario: Scenario, path: Path | None, every: float,
                 on_frame: Callable[[float, dict[str, float]], None] | None,
                 on_progress: Callable[[RunState], None] | None) -> None:
        self.scenario, self.path, self.every = scenario, path, every
        self.zarr_out = path is not None and is_zarr(path)
        self.on_frame, self.on_progress = on_frame, on_progress
        self.stop = SignalStop()
        self.wall0 = 0.0
        self.resumed = 0
        self.start = time.perf_counter()
        self.checkpoints: Checkpoints | None = None
        self.compress = True
        self.history = ""

    def attrs(self, wall: float, outcome: Outcome | None, status: str) -> dict[str, Any]:
        a = _attrs(self.scenario, self.sim.model, self.sim.state, self.wall0 + wall, outcome,
                   status)
        a["history"] = self.history
        if self.zarr_out:
            a["resumed"] = self.resumed
        return a

    def go(self, ckpt: checkpoint.Checkpoint | None) -> Any:
        with self.stop.installed():
            self._build(ckpt)
            return self._finish(self._execute())

    def _build(self, ckpt: checkpoint.Checkpoint | None) -> None:
        """The simulation, its output and its observers."""
        path = self.path
        self.sim = sim = Simulation(self.scenario, state=ckpt.state if ckpt else None)
        mass0 = math.nan
        if ckpt is not None:
            assert path is not None
            mass0 = ckpt.mass0
            self.wall0 = ckpt.wall_seconds
            self.resumed = outputs.stored_resumes(path) + 1
            earlier = outputs.stored_history(path)  # CF: the newest line last
            if earlier:
                self.history = f"{earlier}\n{self.history}"
        _announce(self.scenario, sim.model, sim.state, sim.control, sim.source)
        try:
            if path is not None and self.zarr_out:
                sink: FrameRecorder | ZarrWriter = ZarrWriter(
                    path, sim.grid, self.attrs(0.0, None, "running"),
                    frames=ckpt.frames if ckpt is not None else None,
                    before_placing=lambda: checkpoint_path(path).unlink(missing_ok=True),
                    units=self.scenario.units, compress=self.compress,
                )
            else:
                sink = FrameRecorder(sim.grid, self.scenario.units)
        except (OSError, ValueError) as exc:
            raise ScenarioError(f"{path}: cannot write the result ({one_line(exc)})") from None
        self.output = FrameOutput(sim.grid, sink, self.on_frame, mass0)
        sim.observers.append(self.output)
        if path is not None and self.zarr_out:
            self.checkpoints = Checkpoints(
                path, self.every, self.output, self.stop,
                lambda wall, status: self.attrs(wall, None, status),
                self.scenario.to_toml(), self.scenario.model, self.wall0)
            sim.observers.append(self.checkpoints)
        sim.observers.append(self.stop)
        if self.on_progress is not None:
            sim.observers.append(Progress(self.on_progress))

    def _execute(self) -> Outcome:
        """Run the simulation; every way it can end early becomes a :class:`SimulationError`
        with every frame it saved."""
        sim, state = self.sim, self.sim.state
        self.start = time.perf_counter()
        if self.checkpoints is not None:
            self.checkpoints.restart_clock()
        try:
            with np.errstate(under="ignore"):
                outcome = sim.run()
                assert outcome is not None
                if outcome.status == "max_steps" and self.output.last_time < state.t:
                    self.output.frame(sim, state)
        except (StepFailure, ScenarioError) as exc:  # a source can turn invalid during a run
            self._drop_checkpoint()  # resuming would fail the same way
            raise self.failed(f"failed: {exc}", str(exc)) from None
        except KeyboardInterrupt:
            message = f"interrupted at t={state.t:.6g}"
            raise self.failed(message, message, signal.SIGINT) from None
        except MemoryError:
            message = f"out of memory at t={state.t:.6g}"
            raise self.failed(f"failed: {message}", message) from None
        except OSError as exc:  # a frame or a checkpoint could not be written
            where = getattr(exc, "filename", None) or self.path
            message = f"cannot write {where} ({exc.strerror or one_line(exc)}) at t={state.t:.6g}"
            raise self.failed(f"failed: {message}", message) from None
        except Exception as exc:
            message = f"{type(exc).__name__} at t={state.t:.6g}: {one_line(exc)}"
            self._drop_checkpoint()
            raise self.failed(f"failed: {message}", message) from exc
        return outcome

    def _finish(self, outcome: Outcome) -> Any:
        """The result of a run that ended, written; a stopped run's error."""
        state, path, sink = self.sim.state, self.path, self.output.sink
        if outcome.status == "stopped":
            name = signal.Signals(self.stop.signal).name if self.stop.signal else "signal"
            kept = " (checkpoint kept: resume it)" if self.output.placed else ""
            message = f"interrupted by {name} at t={state.t:.6g}{kept}"
            raise self.failed(f"interrupted at t={state.t:.6g}", message, self.stop.signal)
        wall = time.perf_counter() - self.start
        final = self.attrs(wall, outcome, outcome.status)
        if isinstance(sink, ZarrWriter):
            assert path is not None
            sink.update_attrs(final)
            self._drop_checkpoint()
            return _open_lazy(path)
        ds = sink.dataset(final)
        if path is not None:
            write(ds, path, self.compress)
            partial_path(path).unlink(missing_ok=True)  # an older failed attempt's frames
        return ds

    def _drop_checkpoint(self) -> None:
        if self.checkpoints is not None:
            self.checkpoints.drop()

    def failed(self, status: str, message: str, signum: int | None = None) -> SimulationError:
        """The error of a run that stops early, with every frame it saved written out."""
        wall = time.perf_counter() - self.start
        sink, path = self.output.sink, self.path
        written: Path | None = None
        partial: Any = None
        if isinstance(sink, ZarrWriter):
            assert path is not None
            if sink.placed:
                try:
                    sink.update_attrs(self.attrs(wall, None, status))
                    partial = _open_lazy(path)
                    written = path
                except Exception:  # a frame was cut short: the checkpoint still resumes it
                    partial = None
            else:  # no frame made: the older store (if any) stays as it was
                sink.discard()
        else:
            partial = sink.dataset(self.attrs(wall, None, status))
            if path is not None and len(sink):
                target = partial_path(path)
                try:
                    write(partial, target, self.compress)
                    written = target
                except OSError as exc:
                    message += (f"; its {len(sink)} saved frames could not be written to "
                                f"{target} ({exc.strerror})")
        return SimulationError(message, partial=partial, signal=signum, written=written)


def _attrs(scenario: Scenario, model: Any, state: RunState, wall: float, outcome: Outcome | None,
           status: str) -> dict[str, Any]:
    from grainflow import __version__

    grid = scenario.grid
    p = scenario.params
    static_time = outcome.static_time if outcome and outcome.static_time is not None else math.nan
    units = scenario.units
    scales = ({"length_units": units.length, "time_units": units.time} if units.dimensional
              else {"length_scale": "L: the scenario's length unit (no [units] given)",
                    "time_scale": "T: the scenario's time unit (no [units] given)"})
    return {
        "Conventions": cf.CONVENTIONS,
        "title": scenario.title,
        "source": f"grainflow {__version__}, model {model.name}",
        "references": cf.REFERENCES,
        **scales,
        "model": model.name,
        "alpha": p.alpha,
        "repose_angle": scenario.repose_angle,
        "beta": p.beta,
        "gamma": p.gamma,
        "s": p.s,
        "dx": grid.dx,
        "n": grid.n,
        "length": grid.length,
        "steps": state.steps,
        "rejected_steps": state.rejected,
        "wall_seconds": wall,
        "static": int(outcome is not None and outcome.status == "static"),
        "static_time": static_time,
        "status": status,
        "conservative": int(model.conservative),
        "scenario_name": scenario.name,
        "scenario": scenario.to_toml(),
        "grainflow_version": __version__,
    }


def _announce(scenario: Scenario, model: Any, state: RunState, control: Control,
              source: Any) -> None:
    """Say the size and a rough duration of a run that is large or long, before it starts."""
    nodes = math.prod(scenario.grid.shape)
    remaining = control.save_times[-1] - state.t
    steps = 0.0
    if remaining > 0 and (state.v.any() or not source.is_zero):  # else static from the start
        with np.errstate(all="ignore"):
            dt = control.cfl * float(model.stable_step(state.u, state.v))
        if control.dt_max is not None:
            dt = min(dt, control.dt_max)
        if math.isfinite(dt) and dt > 0:
            steps = remaining / dt
        if control.max_steps is not None:
            steps = min(steps, control.max_steps - state.steps)
    seconds = steps * (_STEP_SECONDS + nodes * _NODE_SECONDS)
    if nodes < limits.LARGE_NODES and seconds < _LONG_RUN:
        return
    layer = 8 * nodes
    count = f"about {steps:.2g}" if math.isfinite(steps) else "more than 1e308"
    limits.notify(
        f"{scenario.grid_label}: {nodes:.3g} nodes, {limits.size_text(layer)} per layer; "
        f"{count} steps of the first step's size, roughly {_duration(seconds)} (an estimate "
        f"from {_STEP_SECONDS * 1e6:g} us per step and {_NODE_SECONDS * 1e9:g} ns per node)"
    )


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "for ever"
    for unit, scale in (("years", 365.25 * 86400), ("days", 86400), ("hours", 3600),
                        ("minutes", 60)):
        if seconds >= 2 * scale:
            return f"{seconds / scale:.2g} {unit}"
    return f"{seconds:.2g} s"


def _load(target: str | Path) -> Scenario:
    """The scenario of a file, or of a shipped example named ``target``."""
    from grainflow.examples import example_path

    path = Path(target)
    if not path.exists() and not str(target).endswith(".toml") and path.name == str(target):
        path = example_path(str(target))
    return Scenario.from_toml(path)


def _open_lazy(path: Path) -> Any:
    import xarray as xr

    return xr.open_zarr(path)
