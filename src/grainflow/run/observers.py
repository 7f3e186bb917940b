"""What watches a run: the saved frames, the checkpoints, the signal stop, the progress bar.

A :class:`~grainflow.run.simulation.Simulation` calls its observers between stretches of
steps, where the stepper's state is complete (every frame up to ``state.t`` emitted, no step
half made), each on its own schedule:

* :meth:`Observer.frame` at every saved time (the scenario's ``save_every`` / ``save_at``);
* :meth:`Observer.progress` after every stretch of steps;
* :meth:`Observer.should_stop` before every stretch; the first observer that returns ``True``
  ends the run with the outcome ``"stopped"``.

:class:`FrameOutput` checks and keeps every frame (in memory, or appended to a Zarr store),
:class:`Checkpoints` writes the full state every ``checkpoint_every`` seconds of wall time and
when a signal asks the run to stop, :class:`SignalStop` turns SIGINT / SIGTERM into that
request, :class:`Progress` hands the state to a progress bar.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grainflow import diagnostics
from grainflow.io import FrameRecorder, ZarrWriter
from grainflow.run import checkpoint
from grainflow.run.outputs import checkpoint_path
from grainflow.run.stepping import RunState, StepFailure

if TYPE_CHECKING:
    from grainflow.run.simulation import Simulation

__all__ = ["Checkpoints", "FrameOutput", "Observer", "Progress", "SignalStop", "check_frame"]


class Observer:
    """A watcher of a run; every hook does nothing unless a subclass says otherwise."""

    def frame(self, sim: Simulation, state: RunState) -> None:
        """Called at every saved time, with the state at that time."""

    def progress(self, sim: Simulation, state: RunState) -> None:
        """Called after every stretch of steps."""

    def should_stop(self, sim: Simulation, state: RunState) -> bool:
        """Called before every stretch of steps; ``True`` ends the run (``"stopped"``)."""
        return False


class Progress(Observer):
    """Hands the state to ``callback`` after every stretch of steps (a progress bar)."""

    def __init__(self, callback: Callable[[RunState], None]) -> None:
        self.callback = callback

    def progress(self, sim: Simulation, state: RunState) -> None:
        self.callback(state)


class SignalStop(Observer):
    """Turns SIGINT / SIGTERM into a request to stop at the next clean point between steps.

    Handlers can only be installed from the main thread (:meth:`installed`); elsewhere (a
    worker thread) the signals keep their usual meaning. A second Ctrl-C interrupts at once, as
    usual.
    """

    def __init__(self) -> None:
        self.signal: int | None = None

    def _handler(self, signum: int, frame: Any) -> None:
        if self.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.signal = signum

    @contextmanager
    def installed(self) -> Iterator[SignalStop]:
        """The handlers, for the length of a ``with`` block."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        old = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)

    def should_stop(self, sim: Simulation, state: RunState) -> bool:
        return self.signal is not None


class FrameOutput(Observer):
    """Checks every saved frame, adds its diagnostics and the mass ledger, and keeps it: in
    memory (:class:`~grainflow.io.FrameRecorder`) or appended to a Zarr store
    (:class:`~grainflow.io.ZarrWriter`); then calls ``on_frame(t, diagnostics)``.

    ``mass0`` is the mass of the run's first frame (of the run a checkpoint continues).
    """

    def __init__(self, grid: Any, sink: FrameRecorder | ZarrWriter,
                 on_frame: Callable[[float, dict[str, float]], None] | None = None,
                 mass0: float = math.nan) -> None:
        self.grid, self.sink, self.on_frame = grid, sink, on_frame
        self.mass0 = mass0

    @property
    def placed(self) -> bool:
        """Whether the output holds a frame of this run (a Zarr store takes the place of an
        older one with its first frame)."""
        return isinstance(self.sink, ZarrWriter) and self.sink.placed

    @property
    def last_time(self) -> float:
        """The time of the last frame kept (``-inf`` before the first)."""
        if len(self.sink) == 0:
            return -math.inf
        if isinstance(self.sink, FrameRecorder):
            return self.sink.times[-1]
        return self.sink.last_time

    def frame(self, sim: Simulation | None, state: RunState) -> None:
        with np.errstate(over="ignore", invalid="ignore"):  # checked just below
            d = diagnostics.frame_diagnostics(self.grid, state.u, state.v)
        mass0 = d["mass"] if math.isnan(self.mass0) else self.mass0
        with np.errstate(over="ignore", invalid="ignore"):
            ledger = d["mass"] - mass0 - state.inflow + state.outflow
        d.update(inflow=state.inflow, outflow=state.outflow, ledger_error=ledger,
                 steps=state.steps)
        check_frame(state, d, self.grid)
        if math.isnan(self.mass0):
            self.mass0 = d["mass"]
        self.sink.add(state.t, state.u, state.v, d)
        if self.on_frame is not None:
            self.on_frame(state.t, d)


class Checkpoints(Observer):
    """Writes the run's full state beside its Zarr store (:func:`checkpoint_path`) every
    ``every`` seconds of wall time, and when ``stop`` has caught a signal.

    No checkpoint is written before the store holds a frame of this run (it would be taken for
    the older store's). ``attrs(wall, status)`` gives the store's attributes, updated with each
    checkpoint; ``wall0`` is the wall time of the run a checkpoint continues.
    """

    def __init__(self, path: Path, every: float, output: FrameOutput, stop: SignalStop,
                 attrs: Callable[[float, str], dict[str, Any]], toml: str, model: str,
                 wall0: float = 0.0) -> None:
        self.path, self.every, self.output, self.stop = path, every, output, stop
        self.attrs, self.toml, self.model, self.wall0 = attrs, toml, model, wall0
        self.start = self.last = time.perf_counter()

    def restart_clock(self) -> None:
        """Count the wall time from now (the run's first step)."""
        self.start = self.last = time.perf_counter()

    def write(self, state: RunState) -> None:
        """Write a checkpoint of ``state`` and the store's attributes now."""
        sink = self.output.sink
        assert isinstance(sink, ZarrWriter)
        wall = time.perf_counter() - self.start
        mass0 = self.output.mass0
        checkpoint.write(checkpoint_path(self.path), checkpoint.Checkpoint(
            state=state, scenario=self.toml, model=self.model, frames=len(sink),
            mass0=mass0, wall_seconds=self.wall0 + wall,
        ))
        sink.update_attrs(self.attrs(wall, "running"))
        self.last = time.perf_counter()

    def should_stop(self, sim: Simulation, state: RunState) -> bool:
        # the stop itself is SignalStop's: here only the checkpoint it asks for
        if not self.output.placed:
            return False
        if self.stop.signal is not None or time.perf_counter() - self.last >= self.every:
            self.write(state)
        return False

    def drop(self) -> None:
        """Remove the checkpoint (the run ended, or resuming it would fail the same way)."""
        if self.output.placed:
            checkpoint_path(self.path).unlink(missing_ok=True)


def check_frame(s: RunState, d: dict[str, float], grid: Any) -> None:
    """No NaN or infinity may reach a result: refuse the frame, naming what is not finite."""
    for name, layer in (("u", s.u), ("v", s.v)):
        bad = ~np.isfinite(layer)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise StepFailure(f"no valid frame at t={s.t:.6g}: {name} is not finite at "
                              f"{grid.describe_node(i)} (value {layer.flat[i]})")
    for name, value in d.items():
        if not math.isfinite(value):
            raise StepFailure(
                f"no valid frame at t={s.t:.6g}: {name} is not finite (value {value}); the "
                "layers hold more than a float can add up"
            )
