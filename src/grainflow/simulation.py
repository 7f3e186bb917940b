"""The Python API: run a scenario and get an :class:`xarray.Dataset`.

``simulate`` is the one entry point the command line, the examples, the sweeps and the studies
share. With ``out`` it also writes the result: a ``.nc`` file once the run ends (atomically,
also the frames of a run that fails), a ``.zarr`` store frame by frame as the run goes, with a
checkpoint of the full stepper state every ``[run] checkpoint_every`` seconds of wall time and
when the run is interrupted (Ctrl-C, SIGTERM), so that ``resume=True`` continues it.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import checkpoint, diagnostics
from grainflow.errors import ScenarioError, SimulationError
from grainflow.io import FrameRecorder, ZarrWriter, is_zarr, write
from grainflow.models import MODELS
from grainflow.scenario import Scenario
from grainflow.stepping import Control, Outcome, RunState, StepFailure, evolve

__all__ = ["checkpoint_path", "prepare", "simulate"]

#: Statuses of a run that has ended (a store with one of them has nothing to resume).
_FINISHED = ("completed", "static", "max_steps")


def prepare(scenario: Scenario, model: str | None = None) -> tuple[Any, RunState, Control]:
    """Build the model instance, initial state and step control of a scenario."""
    if model is not None and model != scenario.model:
        scenario = scenario.with_overrides({"model.name": model})
    cls = MODELS[scenario.model]
    grid = scenario.grid
    instance = cls(scenario.params, grid)
    u, v = scenario.initial_state()
    state = RunState(t=0.0, u=u, v=v, max_bound=float((u + v).max()))
    run = scenario.run
    control = Control(
        save_times=run.save_times,
        cfl=run.cfl,
        dt_max=run.dt,
        max_steps=run.max_steps,
        scheme=getattr(instance, "scheme", "euler"),
    )
    return instance, state, control


def _attrs(scenario: Scenario, model: Any, state: RunState, wall: float, outcome: Outcome | None,
           status: str) -> dict[str, Any]:
    from grainflow import __version__

    grid = scenario.grid
    p = scenario.params
    static_time = outcome.static_time if outcome and outcome.static_time is not None else math.nan
    return {
        "model": model.name,
        "alpha": p.alpha,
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


class _StopRequest:
    """Turns SIGINT / SIGTERM into a request to stop at the next clean point between steps.

    Handlers can only be installed from the main thread; elsewhere (a worker thread) the
    signals keep their usual meaning. A second Ctrl-C interrupts at once, as usual.
    """

    def __init__(self) -> None:
        self.signal: int | None = None

    def _handler(self, signum: int, frame: Any) -> None:
        if self.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal = signum

    @contextmanager
    def installed(self) -> Iterator[_StopRequest]:
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)


def checkpoint_path(store: str | Path) -> Path:
    """The checkpoint file of a run written to the Zarr store ``store``: ``store.checkpoint.npz``.

    It sits beside the store (a Zarr reader lists every entry inside one) and exists only while
    the run is unfinished: it is removed when the run ends or fails.
    """
    store = Path(store)
    return store.with_name(store.name + ".checkpoint.npz")


def _resume_point(path: Path, scenario: Scenario) -> checkpoint.Checkpoint | None:
    """The checkpoint to continue from, or ``None`` to start from the beginning."""
    ckpt_path = checkpoint_path(path)
    if not ckpt_path.exists():
        return None
    ckpt = checkpoint.read(ckpt_path)
    changed = checkpoint.compare_scenarios(ckpt.scenario, scenario.to_toml())
    if changed:
        raise ScenarioError(
            f"{path}: cannot resume, the checkpoint is of another run "
            f"(differs in {', '.join(changed[:5])}{' ...' if len(changed) > 5 else ''})"
        )
    if ckpt.state.u.shape != scenario.grid.shape:
        raise ScenarioError(f"{path}: checkpoint layers have shape {ckpt.state.u.shape}, "
                            f"the grid needs {scenario.grid.shape}")
    return ckpt


def _stored_status(path: Path) -> str | None:
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", use_consolidated=False)
        return str(group.attrs.get("status", ""))
    except Exception:  # not a readable store: treat as absent
        return None


def simulate(
    scenario: Scenario | str,
    model: str | None = None,
    *,
    on_frame: Callable[[float, dict[str, float]], None] | None = None,
    on_progress: Callable[[RunState], None] | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    checkpoint_every: float | None = None,
) -> Any:
    """Run a scenario to its end time (or its static state).

    Parameters
    ----------
    scenario
        A :class:`~grainflow.scenario.Scenario`, or the path of a scenario file.
    model
        Run this registered model instead of the scenario's ``[model] name``.
    on_frame
        Called with ``(t, diagnostics)`` after each saved frame.
    on_progress
        Called with the run state every few steps.
    out
        Where to write the result: ``None`` (keep it in memory only), a ``.nc`` path (written
        atomically when the run ends, or with the saved frames when it fails or is
        interrupted) or a ``.zarr`` path (each frame appended as it is saved, checkpoints of
        the run beside it, see :func:`checkpoint_path`).
    resume
        With a ``.zarr`` ``out``: continue from the store's checkpoint. The checkpoint must be
        of the same scenario (only ``run.checkpoint_every``, ``title`` and ``description`` may
        differ). Without a checkpoint the run starts from the beginning, unless the store
        holds a finished run, which is then returned as it is.
    checkpoint_every
        Wall-clock seconds between checkpoints (default: the scenario's
        ``[run] checkpoint_every``, 60).

    Returns
    -------
    xarray.Dataset
        ``u``, ``v`` on ``(time, x)``; ``mass``, ``max_height``, ``max_slope``, ``inflow``,
        ``outflow``, ``ledger_error``, ``steps`` on ``time``; run attributes. For a ``.zarr``
        output it reads lazily from the store.

    Raises
    ------
    ScenarioError
        If the scenario is invalid, ``out`` cannot hold the result, or a checkpoint does not
        belong to this scenario.
    SimulationError
        If the run cannot continue or is interrupted; ``err.partial`` holds every frame saved
        before it (for a ``.zarr`` output, read from the store, which also keeps a checkpoint
        of an interrupted run).

    Notes
    -----
    A checkpoint is taken between two steps, where the stepper's state is complete (see
    :func:`grainflow.stepping.evolve`). The stepper is deterministic, so a run resumed from a
    checkpoint ends with the same arrays as a run that was never interrupted, and the store
    is cut back to the frames the checkpoint knows of before the run continues: no frame is
    lost or saved twice. Numba's thread count does not change the 1-D kernels; the 2-D ones
    share rows between threads without reductions across them.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    if model is not None:  # validated as the scenario's own name, with a suggestion
        scenario = scenario.with_overrides({"model.name": model})
    path = Path(out) if out is not None else None
    zarr_out = path is not None and is_zarr(path)
    if resume and not zarr_out:
        raise ScenarioError(f"resume needs a .zarr output, got {str(path) if path else 'none'}")
    if path is not None and zarr_out and path.exists() and not (
        (path / "zarr.json").exists() or (path / ".zgroup").exists()
    ):
        raise ScenarioError(f"{path} exists and is not a Zarr store; not replacing it")
    every = float(checkpoint_every if checkpoint_every is not None
                  else scenario.run.checkpoint_every)
    if not every > 0:
        raise ScenarioError(f"checkpoint_every must be > 0, got {every:g}")

    instance, state, control = prepare(scenario)
    grid = scenario.grid
    source = scenario.source()
    toml_text = scenario.to_toml()
    mass0: list[float] = []
    wall0 = 0.0
    resumed = 0
    ckpt: checkpoint.Checkpoint | None = None
    if zarr_out:
        assert path is not None
        if resume:
            ckpt = _resume_point(path, scenario)
            if ckpt is None and path.exists() and _stored_status(path) in _FINISHED:
                return _open_lazy(path)
        elif (checkpoint_path(path)).exists():
            raise ScenarioError(
                f"{path} holds an interrupted run; resume it (--resume) or remove it to start again"
            )
    if ckpt is not None:
        assert path is not None
        state = ckpt.state
        if not math.isnan(ckpt.mass0):
            mass0.append(ckpt.mass0)
        wall0 = ckpt.wall_seconds
        resumed = _stored_resumes(path) + 1

    def attrs(wall: float, outcome: Outcome | None, status: str) -> dict[str, Any]:
        a = _attrs(scenario, instance, state, wall0 + wall, outcome, status)
        if zarr_out:
            a["resumed"] = resumed
        return a

    sink: FrameRecorder | ZarrWriter
    try:
        if zarr_out:
            assert path is not None
            frames = ckpt.frames if ckpt is not None else None
            sink = ZarrWriter(path, grid, attrs(0.0, None, "running"), frames=frames)
        else:
            sink = FrameRecorder(grid)
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: cannot write the result ({exc})") from None

    def record(s: RunState) -> None:
        d = diagnostics.frame_diagnostics(grid, s.u, s.v)
        if not mass0:
            mass0.append(d["mass"])
        d.update(
            inflow=s.inflow,
            outflow=s.outflow,
            ledger_error=d["mass"] - mass0[0] - s.inflow + s.outflow,
            steps=s.steps,
        )
        sink.add(s.t, s.u, s.v, d)
        if on_frame is not None:
            on_frame(s.t, d)

    start = time.perf_counter()
    stop = _StopRequest()
    last_checkpoint = [start]

    def save_checkpoint(s: RunState) -> None:
        assert path is not None and isinstance(sink, ZarrWriter)
        wall = time.perf_counter() - start
        checkpoint.write(checkpoint_path(path), checkpoint.Checkpoint(
            state=s, scenario=toml_text, model=scenario.model, frames=len(sink),
            mass0=mass0[0] if mass0 else math.nan, wall_seconds=wall0 + wall,
        ))
        sink.update_attrs(attrs(wall, None, "running"))
        last_checkpoint[0] = time.perf_counter()

    def should_stop(s: RunState) -> bool:
        if stop.signal is not None:
            if zarr_out:
                save_checkpoint(s)
            return True
        if zarr_out and time.perf_counter() - last_checkpoint[0] >= every:
            save_checkpoint(s)
        return False

    def failed(status: str, message: str, signum: int | None = None) -> SimulationError:
        wall = time.perf_counter() - start
        if isinstance(sink, ZarrWriter):
            assert path is not None
            try:
                sink.update_attrs(attrs(wall, None, status))
                partial = _open_lazy(path)
            except Exception:  # a frame was cut short: the checkpoint still resumes the run
                partial = None
        else:
            partial = sink.dataset(attrs(wall, None, status))
            if path is not None and len(sink):
                write(partial, path)
        return SimulationError(message, partial=partial, signal=signum)

    outcome: Outcome | None = None
    try:
        with stop.installed(), np.errstate(under="ignore"):
            outcome = evolve(instance, state, source, grid, control, record, on_progress,
                             should_stop)
    except StepFailure as exc:
        if zarr_out:
            assert path is not None
            (checkpoint_path(path)).unlink(missing_ok=True)  # resuming would fail the same way
        raise failed(f"failed: {exc}", str(exc)) from None
    except KeyboardInterrupt:
        message = f"interrupted at t={state.t:.6g}"
        raise failed(message, message, signal.SIGINT) from None
    if outcome.status == "stopped":
        name = signal.Signals(stop.signal).name if stop.signal is not None else "signal"
        kept = " (checkpoint kept: resume it)" if zarr_out else ""
        message = f"interrupted by {name} at t={state.t:.6g}{kept}"
        raise failed(f"interrupted at t={state.t:.6g}", message, stop.signal)
    wall = time.perf_counter() - start
    if outcome.status == "max_steps" and (len(sink) == 0 or _last_time(sink) < state.t):
        record(state)
    final = attrs(wall, outcome, outcome.status)
    if isinstance(sink, ZarrWriter):
        assert path is not None
        sink.update_attrs(final)
        (checkpoint_path(path)).unlink(missing_ok=True)
        return _open_lazy(path)
    ds = sink.dataset(final)
    if path is not None:
        write(ds, path)
    return ds


def _last_time(sink: FrameRecorder | ZarrWriter) -> float:
    if isinstance(sink, FrameRecorder):
        return sink.times[-1]
    return sink.last_time


def _stored_resumes(path: Path) -> int:
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", use_consolidated=False)
        return int(group.attrs.get("resumed", 0))  # type: ignore[arg-type]
    except Exception:
        return 0


def _open_lazy(path: Path) -> Any:
    import xarray as xr

    return xr.open_zarr(path)

