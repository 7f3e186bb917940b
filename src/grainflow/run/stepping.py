"""The one accept/reject loop of every model: compiled stretches of steps, Python between them.

Each step is proposed as ``cfl * model.stable_step(u, v)`` (never more than the user's ``dt``,
never past the next saved time), taken, and checked against the properties the model
guarantees (Section 5). A step that fails the check is halved and retried (Remark 4.1); a step
that still fails after ``max_halvings`` halvings stops the run with :class:`StepFailure`, and so
do a step too small to change ``t`` and a cumulative inflow or outflow that is no longer a
finite number. Since every step starts again from the stable step, the step size cannot shrink
toward zero over a run, and the loop stops by itself at the static state (the rolling layer is
gone and no source pours, or a full step changes nothing).

The steps themselves are made by the compiled loop of the model's family
(:mod:`grainflow.kernels.loop`), the only place the loop is written. A :class:`Stepper` hands
it one stretch of steps at a time (:meth:`Stepper.stretch`) and, between stretches, emits the
saved frames, reports progress and asks ``should_stop`` (where checkpoints are written):
:class:`grainflow.run.simulation.Simulation` and :func:`evolve` are both that loop over
stretches. Continuum models are advanced by an explicit strong-stability-preserving
Runge-Kutta scheme, given as data in :data:`grainflow.models.continuum.SCHEMES` (Shu-Osher
form).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numba
import numpy as np

from grainflow.kernels import checks, loop, program, stencil_codegen
from grainflow.models.continuum import SCHEMES

if TYPE_CHECKING:
    from grainflow.scenarios.inputs import Source

__all__ = [
    "BURST", "SCHEMES", "Control", "Outcome", "RunState", "StepCheck", "StepFailure", "Stepper",
    "evolve", "step_check",
]

#: A frame, progress or stop hook: called with the run's state.
Hook = Callable[["RunState"], None]

#: Most steps the compiled loop makes before it hands back (progress, Ctrl-C, checkpoints).
BURST = 2048

_ENFORCE_BITS = {
    "nonnegative": checks.ENFORCE_NONNEG,
    "monotone_u": checks.ENFORCE_MONOTONE,
    "slope": checks.ENFORCE_SLOPE,
    "max_height": checks.ENFORCE_MAX,
}
LIMITER_FAILED = loop.LIMITER_FAILED
_MESSAGES = {**checks.MESSAGES, LIMITER_FAILED: "the inflow limiter did not settle"}


class StepFailure(RuntimeError):
    """No valid step could be made; the message says why and where."""


@dataclass
class RunState:
    """Everything the stepper needs to continue a run (also what a checkpoint holds)."""

    t: float
    u: np.ndarray
    v: np.ndarray
    max_bound: float  # initial max(u+v): the bound of Property 5.1
    dt: float = math.nan  # last accepted step
    steps: int = 0
    rejected: int = 0
    inflow: float = 0.0
    outflow: float = 0.0
    next_save: int = 0  # index of the next saved time to emit


@dataclass(frozen=True)
class Control:
    """Step-size control of one run (a continuum model's scheme is the model's own, in its
    :meth:`loop_family`)."""

    save_times: tuple[float, ...]
    cfl: float = 0.9
    dt_max: float | None = None
    max_steps: int | None = None
    max_halvings: int = 40
    burst: int | None = None  # most steps between two calls of should_stop (None: automatic)


@dataclass
class Outcome:
    """How a run ended: ``"completed"``, ``"static"``, ``"max_steps"`` or ``"stopped"``."""

    status: str
    static_time: float | None = None
    extra: dict[str, float] = field(default_factory=dict)


class StepCheck(NamedTuple):
    """How the stepper checks a tentative step (see :func:`step_check`)."""

    check: Callable[..., int]
    enforce: int
    tol: float
    still: float


def step_check(model: object, state: RunState, source: Source, grid: object) -> StepCheck:
    """The check the stepper applies to every tentative step of ``model`` on ``grid``.

    ``check`` is :func:`grainflow.kernels.checks.check_1d` or ``check_2d`` with the table's node
    kinds; ``enforce`` the bits of the model's guarantees (Property 5.1 only when nothing
    pours); ``tol`` the round-off allowed in a check and ``still`` the change below which the
    state counts as static, both relative to ``max(max(u+v), alpha*length)``.
    """
    enforce = 0
    for name in model.guarantees:  # type: ignore[attr-defined]
        enforce |= _ENFORCE_BITS[name]
    if not source.is_zero:
        enforce &= ~checks.ENFORCE_MAX  # Property 5.1 holds without a source only
    alpha = model.params.alpha  # type: ignore[attr-defined]
    scale = max(state.max_bound, alpha * grid.length)  # type: ignore[attr-defined]
    check: Callable[..., int]
    if state.u.ndim == 1:
        check = checks.check_1d
    elif getattr(model, "stencil", None) is not None and model.stencil.count > 4:  # type: ignore
        kernels = stencil_codegen.load(model.stencil.count)  # type: ignore[attr-defined]
        check = functools.partial(
            kernels.check_stencil, kinds=grid.kinds, opn=model.open_directions)  # type: ignore
    else:  # the check must know the table's walls: no slope is taken toward one
        check = functools.partial(checks.check_2d, kinds=grid.kinds)  # type: ignore[attr-defined]
    return StepCheck(check, enforce, 1e-12 * scale, 1e-14 * scale)


def evolve(
    model: object,
    state: RunState,
    source: Source,
    grid: object,
    control: Control,
    on_frame: Callable[[RunState], None],
    on_progress: Callable[[RunState], None] | None = None,
    should_stop: Callable[[RunState], bool] | None = None,
) -> Outcome:
    """Advance ``state`` in place through every saved time.

    Parameters
    ----------
    model
        A registered model instance (discrete or continuum).
    state
        The state to advance; its arrays are replaced, never resized.
    source
        The source term.
    grid
        The mesh (for ``dx``, the interior measure and messages).
    control
        Saved times and step control.
    on_frame
        Called with the state at every saved time (and at the static state's remaining times).
    on_progress
        Called every few steps, for progress bars.
    should_stop
        Called between stretches of steps (up to the next saved time, at most
        :data:`BURST` steps, about a tenth of a second on a large table; every step with
        ``Control(burst=1)``), where ``state`` is a clean point to resume from (every frame up
        to ``state.t`` emitted, no step half made): the place to write a checkpoint. Returning
        ``True`` ends the run with the outcome ``"stopped"``; calling :func:`evolve` again with
        the same state continues it exactly as if it had not stopped.

    Returns
    -------
    Outcome

    Raises
    ------
    StepFailure
        If no valid step can be made; every frame before it has been passed to ``on_frame``.
    """
    stepper = Stepper(model, state, source, grid, control)
    while True:
        outcome = stepper.stretch(on_frame, on_progress, should_stop)
        if outcome is not None:
            return outcome


class Stepper:
    """The accept/reject loop of one run, a stretch at a time (see the module docstring).

    Each call of :meth:`stretch` emits the frames that are due, then either ends the run (every
    frame emitted, ``max_steps`` reached, ``should_stop`` asked for it) or makes one stretch of
    steps in the compiled loop: up to the next saved time (or ``until``), at most
    :data:`BURST` steps.
    """

    def __init__(self, model: object, state: RunState, source: Source, grid: object,
                 control: Control) -> None:
        self.state, self.grid, self.control = state, grid, control
        self.save = control.save_times
        bound = state.max_bound if source.is_zero else math.inf  # Property 5.1, for the limiter
        _check, enforce, tol, still = step_check(model, state, source, grid)
        self.info = np.zeros(8)
        self.t_tol = 1e-12 * self.save[-1]
        # what a source that does not change pours per unit time and area, summed once
        fixed_sum = None
        if not source.time_dependent:
            fixed_sum = float(grid.interior_sum(source.at(0.0)))  # type: ignore[attr-defined]
        self.burst = _Burst(model.loop_family(), control, state, enforce, tol,  # type: ignore
                            still, bound, source, float(grid.cell_measure),  # type: ignore
                            fixed_sum)

    def stretch(self, on_frame: Hook, on_progress: Hook | None = None,
                should_stop: Callable[[RunState], bool] | None = None,
                until: float | None = None) -> Outcome | None:
        """Emit the due frames and make one stretch of steps; the outcome once the run ends,
        else ``None``. ``until`` ends the stretch there if it comes before the next saved
        time."""
        state, save, info = self.state, self.save, self.info
        while state.next_save < len(save) and state.t >= save[state.next_save] - self.t_tol:
            on_frame(state)
            state.next_save += 1
        if state.next_save >= len(save):
            return Outcome("completed")
        if self.control.max_steps is not None and state.steps >= self.control.max_steps:
            return Outcome("max_steps")
        if should_stop is not None and should_stop(state):
            return Outcome("stopped")
        target = save[state.next_save] if until is None else min(until, save[state.next_save])
        status = self.burst.run(state, target, self.t_tol, info)
        if on_progress is not None:
            on_progress(state)
        if status == loop.FAILED:
            raise _failure(state, self.grid, int(info[6]), info, state.dt)
        if status == loop.NONFINITE:
            _check_ledger(state, *((info[7], 0.0) if info[6] == 0.0 else (0.0, info[7])))
        if status == loop.STALLED:
            raise _stalled(state, self.grid, state.dt)
        if status == loop.STATIC:
            return _static_tail(state, save, on_frame, self.burst.static_time)
        return None


def _failure(state: RunState, grid: Any, code: int, info: np.ndarray, dt: float) -> StepFailure:
    """The one-line error of a step that no halving made valid (``dt``: the last one tried)."""
    node = int(info[0])
    where = grid.describe_node(node) if node >= 0 else "some node"
    return StepFailure(
        f"no valid step at t={state.t:.6g}: {_MESSAGES[code]} at {where} "
        f"(value {info[1]:.6g}) even with dt={dt:.3g}"
    )


def _stalled(state: RunState, grid: Any, dt: float) -> StepFailure:
    """A step too small to change ``t``: the run would go on for ever without advancing."""
    node = int(np.argmax(state.v))
    return StepFailure(
        f"no valid step at t={state.t:.6g}: the stable step dt={dt:.3g} is below the round-off "
        f"of t, the largest rolling layer v={float(state.v.flat[node]):.6g} is at "
        f"{grid.describe_node(node)}"
    )


def _check_ledger(state: RunState, inflow: float, outflow: float) -> None:
    """The cumulative inflow and outflow must stay finite numbers."""
    for name, value in (("inflow", inflow), ("outflow", outflow)):
        if not math.isfinite(value):
            raise StepFailure(
                f"no valid step at t={state.t:.6g}: the cumulative {name} is not finite "
                f"(value {value:.6g}); the source pours more than a float can hold"
            )


def _static_tail(state: RunState, save: tuple[float, ...], on_frame: Callable[[RunState], None],
                 static_time: float) -> Outcome:
    """Emit the remaining saved times of a run that reached its static state."""
    while state.next_save < len(save):
        state.t = max(state.t, save[state.next_save])
        on_frame(state)
        state.next_save += 1
    return Outcome("static", static_time=static_time)


class _Burst:
    """Runs stretches of :func:`evolve`'s loop in the compiled loop of the model's family
    (:data:`grainflow.kernels.loop.ADVANCE`): up to the next saved time, or :data:`BURST` steps,
    or about :data:`_BURST_CELLS` node-steps on a large table, whichever comes first."""

    def __init__(self, family: tuple[int, tuple[float, ...], tuple[np.ndarray, ...]],
                 control: Control, state: RunState, enforce: int, tol: float, still: float,
                 bound: float, source: Source, measure: float,
                 source_sum: float | None) -> None:
        self.code, self.prm, self.ws = family
        self.control, self.source = control, source
        self.enforce, self.tol, self.still, self.bound = enforce, tol, still, bound
        self.measure = measure
        self.source_sum = 0.0 if source_sum is None else source_sum
        self.timed = source.time_dependent
        self.f = np.array(source.at(0.0), dtype=float)  # the loop writes a timed source here
        self.u_new, self.v_new = np.empty_like(state.u), np.empty_like(state.v)
        cells = int(np.prod(state.u.shape))
        self.given = loop.no_program()  # the src of a step whose f is given
        self.src = self.given
        compiled = source.program() if self.timed else None
        if compiled is not None:  # evaluated in the compiled loop, one stack per thread
            bands = 1 if cells < _PARALLEL_SOURCE_CELLS else max(1, numba.get_num_threads())
            self.src = (*compiled, program.workspace(compiled[0], state.u.shape[-1], bands))
        # a source evaluated by NumPy is evaluated before every step, by Python
        self.by_python = self.timed and compiled is None
        self.burst = 1 if self.by_python else max(1, min(BURST, _BURST_CELLS // cells))
        if control.burst is not None:
            self.burst = max(1, min(self.burst, control.burst))
        self.ledger = np.zeros(8)
        self.static_time = math.nan
        # numba starts its threads when a parallel kernel is compiled or loaded from its
        # cache, but not when a cached loop that calls one is loaded (numba issue 8578): that
        # call would then jump to nothing, so the threads are started here, before the loop
        numba.get_num_threads()

    def run(self, state: RunState, target: float, t_tol: float, info: np.ndarray) -> int:
        """Advance ``state`` toward ``target``; returns the compiled loop's status."""
        c = self.control
        limit = state.steps + self.burst
        if c.max_steps is not None:
            limit = min(limit, c.max_steps)
        if self.by_python:  # evaluated at the start of each step
            self.f = np.ascontiguousarray(self.source.at(state.t), dtype=float)
        status = self._advance(state, limit, target, t_tol, info, self.src)
        if status == loop.SOURCE:  # the program flagged a value: NumPy evaluates (or says
            self.f = np.array(self.source.at(state.t), dtype=float)  # what is wrong) ...
            status = self._advance(state, state.steps + 1, target, t_tol, info,
                                   self.given)  # ... and the step runs with it
        return status

    def _advance(self, state: RunState, limit: int, target: float, t_tol: float,
                 info: np.ndarray, src: tuple[np.ndarray, ...]) -> int:
        c = self.control
        ctl = loop.control(target, t_tol, c.cfl, math.inf if c.dt_max is None else c.dt_max,
                           c.max_halvings, limit, state.max_bound, self.tol, self.still,
                           self.enforce, self.bound, self.source.is_zero, self.timed,
                           self.measure, self.source_sum)
        ledger = self.ledger
        ledger[:] = (state.t, state.dt, state.steps, state.rejected, state.inflow,
                     state.outflow, math.nan, 0.0)
        entry = loop.ADVANCE_SOURCE if src[0].shape[0] > 0 else loop.ADVANCE
        status = int(entry[self.code](state.u, state.v, self.u_new, self.v_new, self.f,
                                      self.ws, self.prm, ctl, info, ledger, src))
        if ledger[7]:  # the state ended in the other pair of buffers
            state.u, self.u_new = self.u_new, state.u
            state.v, self.v_new = self.v_new, state.v
        state.t, state.dt = float(ledger[0]), float(ledger[1])
        state.steps, state.rejected = int(ledger[2]), int(ledger[3])
        state.inflow, state.outflow = float(ledger[4]), float(ledger[5])
        self.static_time = float(ledger[6])
        return status


#: Fewest nodes on which a compiled source is evaluated by more than one thread.
_PARALLEL_SOURCE_CELLS = 65_536

#: Node-steps per stretch of the compiled loop on a large table (about a tenth of a second),
#: so that progress, Ctrl-C and checkpoints are seen often.
_BURST_CELLS = 4_000_000
