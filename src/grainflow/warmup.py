"""Compiling the kernels ahead of a run, and saying so while it takes long.

numba compiles a kernel the first time it is called and keeps it in the per-user cache of
:mod:`grainflow.kernels`; later runs load it. :func:`warm` makes a run of two steps on a tiny
copy of a scenario — the same model, dimension, stencil and kind of source — so that exactly the
kernels a run of it needs are compiled (or loaded) before the run starts; :func:`warm_all` does
it for every model, which is what ``grainflow compile`` runs.

On a 2-D table, with a second core, a warm-up still running after :data:`BESIDE_AFTER` seconds
(it is compiling, not loading) starts a second process that compiles the check of the steps and
then the kernels of a frame's diagnostics (:func:`compile_check`) while this one compiles the
step: the check is a third of the compile time of the 16-direction ``cone`` (22.9 s in one
process, 15.5 s with the second; docs/performance.md). The tiny run saves no frame before its
steps, so that the step is compiled first and the frame's kernels last. The run then loads what
the second process compiled from the cache; if it gets there first it compiles it itself, and
the second process is stopped when the warm-up ends.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["BESIDE_AFTER", "announcing", "compile_check", "tiny", "warm", "warm_all"]

#: Seconds after which a 2-D warm-up that is still running compiles its check in a second
#: process (loading the compiled kernels of ``cone`` from the cache takes about 1 s).
BESIDE_AFTER = 2.0


def tiny(model: str, ndim: int, source: str = "none", directions: int | None = None) -> Any:
    """A scenario of two steps on a tiny table that calls the kernels a run of ``model`` on a
    ``ndim``-D table calls; ``source`` is ``"none"``, ``"fixed"`` or ``"timed"``. Its one frame
    is saved after the steps (at the end of the run), so that the loop of the steps is the
    first kernel compiled."""
    from grainflow.scenarios import Scenario

    f = {"none": "0", "fixed": "0.5*(x > 0.3)*(x < 0.7)",
         "timed": "0.5*(x > 0.3)*(x < 0.7)*(t < 1)"}[source]
    grid: dict[str, Any] = {"length": 1.0, "n": 8}
    v = "0.01*(x > 0.3)*(x < 0.7)"
    if ndim == 2:
        grid = {"length": [1.0, 1.0], "n": [8, 8]}
        v = "0.01*(x > 0.3)*(x < 0.7)*(y > 0.3)*(y < 0.7)"
    spec: dict[str, Any] = {"name": model}
    if directions is not None:
        spec["directions"] = directions
    return Scenario.from_dict({
        "model": spec, "grid": grid,
        "initial": {"u": "0", "v": v}, "source": {"f": f},
        "run": {"t_end": 1.0, "save_at": [1.0], "max_steps": 2},
    }, name="warm-up")


def _source_kind(scenario: Any) -> str:
    src = scenario.source()
    if src.is_zero:
        return "none"
    return "timed" if src.time_dependent else "fixed"


def compile_check(model: str, ndim: int, source: str = "none",
                  directions: int | None = None) -> None:
    """Compile (or load) the check of the steps of :func:`tiny`'s scenario, then the kernels of
    a frame's diagnostics, and nothing else: the same kernels, with the same argument types, as
    a run of it calls; the first run needs the check inside the loop of its steps, and the
    frame's kernels after it."""
    import numpy as np

    from grainflow.diagnostics import frame_diagnostics
    from grainflow.run.simulation import prepare
    from grainflow.run.stepping import step_check

    scenario = tiny(model, ndim, source, directions)
    instance, state, _ = prepare(scenario)
    check = step_check(instance, state, scenario.source(), scenario.grid)
    u, v = state.u, state.v
    check.check(u, v, u.copy(), v.copy(), scenario.grid.dx, scenario.params.alpha,
                state.max_bound, check.tol, check.enforce, np.zeros(8))
    frame_diagnostics(scenario.grid, u, v)


@contextmanager
def _after(seconds: float, action: Callable[[], None]) -> Iterator[None]:
    """Call ``action`` (in a thread) if the block is still running after ``seconds``; when the
    block ends, wait until the action, if it began, has returned."""
    done = threading.Event()

    def wait() -> None:
        if not done.wait(seconds):
            action()

    timer = threading.Thread(target=wait, daemon=True)
    timer.start()
    try:
        yield
    finally:
        done.set()
        timer.join()


@contextmanager
def _check_beside(case: tuple[str, int, str, int | None], after: float) -> Iterator[None]:
    """Run :func:`compile_check` of ``case`` in a second process if the block still runs after
    ``after`` seconds and a second core is there; stop that process when the block ends."""
    from grainflow.threads import available_cores

    if case[1] != 2 or available_cores() < 2:
        yield
        return
    helper: list[subprocess.Popen[bytes]] = []

    def start() -> None:
        model, ndim, source, directions = case
        helper.append(subprocess.Popen(
            [sys.executable, "-m", "grainflow.warmup", model, str(ndim), source,
             str(directions or 0)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=os.environ.copy()))

    try:
        with _after(after, start):
            yield
    finally:
        for proc in helper:
            if proc.poll() is None:  # the run compiled the check itself: no longer needed
                proc.terminate()
            proc.wait()


def warm(scenario: Any, beside: float | None = BESIDE_AFTER) -> float:
    """Compile (or load) the kernels a run of ``scenario`` needs; return the seconds it took.

    ``beside``: the seconds after which a 2-D warm-up still running compiles its check in a
    second process (``None``: never).
    """
    from grainflow.run.simulation import simulate

    start = time.perf_counter()
    ndim = int(scenario.grid.ndim)
    directions = scenario.params.directions if ndim == 2 and \
        scenario.params.directions != 4 else None
    case = (scenario.model, ndim, _source_kind(scenario), directions)
    run = tiny(*case)
    if beside is None:
        _stage_first(run)
        simulate(run)
    else:
        with _check_beside(case, beside):
            _stage_first(run)
            simulate(run)
    return time.perf_counter() - start


def _stage_first(scenario: Any) -> None:
    """On a 2-D table, compile a continuum model's SSP stage by itself (through its tendency,
    the same kernel) before the loop that calls it: numba then takes half the time (37 s
    against 72 s inside the loop's compile, docs/performance.md)."""
    import numpy as np

    from grainflow.run.simulation import prepare

    if scenario.grid.ndim != 2:
        return
    instance, state, _ = prepare(scenario)
    if instance.kind != "continuum":
        return
    du, dv = np.empty_like(state.u), np.empty_like(state.v)
    instance.tendency(state.u, state.v, np.zeros_like(state.u), du, dv)


def warm_all(every_stencil: bool = False,
             on_case: Callable[[str, float], None] | None = None) -> float:
    """:func:`warm` for every model on 1-D and 2-D tables, with each kind of source (and, with
    ``every_stencil``, the 8- and 16-direction stencils); returns the total seconds."""
    from grainflow.errors import ScenarioError
    from grainflow.models import MODELS
    from grainflow.run.simulation import simulate

    total = 0.0
    for name, cls in MODELS.items():
        for ndim in (1, 2):
            stencils: tuple[int | None, ...] = (None,)
            if ndim == 2 and cls.kind == "discrete" and every_stencil:
                stencils = (None, 8, 16)
            for directions in stencils:
                for source in ("none", "fixed", "timed"):
                    start = time.perf_counter()
                    try:
                        simulate(tiny(name, ndim, source, directions))
                    except ScenarioError:  # a model that does not run on this table (BCRE, 2-D)
                        break
                    took = time.perf_counter() - start
                    total += took
                    if on_case is not None:
                        label = f"{name}, {ndim}-D" + (f", {directions} directions"
                                                       if directions else "")
                        on_case(f"{label}, source {source}", took)
    return total


@contextmanager
def announcing(say: Callable[[str], None], after: float = 2.0) -> Iterator[None]:
    """Say ``compiling kernels (once per machine)`` if the block is still running after
    ``after`` seconds, and how long it took when it ends; say nothing if it was quick."""
    said = threading.Event()
    start = time.perf_counter()

    def notice() -> None:
        said.set()
        say("compiling kernels (once per machine) ...")

    try:
        with _after(after, notice):
            yield
    finally:
        if said.is_set():
            say(f"compiled in {time.perf_counter() - start:.1f} s; later runs load them")


if __name__ == "__main__":  # the second process of a warm-up: MODEL NDIM SOURCE DIRECTIONS
    _model, _ndim, _source, _directions = sys.argv[1:5]
    compile_check(_model, int(_ndim), _source, int(_directions) or None)
