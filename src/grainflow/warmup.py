"""Compiling the kernels ahead of a run, and saying so while it takes long.

numba compiles a kernel the first time it is called and keeps it in the per-user cache of
:mod:`grainflow.kernels`; later runs load it. :func:`warm` makes a run of two steps on a tiny
copy of a scenario — the same model, dimension, stencil and kind of source — so that exactly the
kernels a run of it needs are compiled (or loaded) before the run starts; :func:`warm_all` does
it for every model, which is what ``grainflow compile`` runs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["announcing", "tiny", "warm", "warm_all"]


def tiny(model: str, ndim: int, source: str = "none", directions: int | None = None) -> Any:
    """A scenario of two steps on a tiny table that calls the kernels a run of ``model`` on a
    ``ndim``-D table calls; ``source`` is ``"none"``, ``"fixed"`` or ``"timed"``."""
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
        "run": {"t_end": 1.0, "save_at": [0.0, 1.0], "max_steps": 2},
    }, name="warm-up")


def _source_kind(scenario: Any) -> str:
    src = scenario.source()
    if src.is_zero:
        return "none"
    return "timed" if src.time_dependent else "fixed"


def warm(scenario: Any) -> float:
    """Compile (or load) the kernels a run of ``scenario`` needs; return the seconds it took."""
    from grainflow.run.simulation import simulate

    start = time.perf_counter()
    ndim = int(scenario.grid.ndim)
    directions = scenario.params.directions if ndim == 2 and \
        scenario.params.directions != 4 else None
    simulate(tiny(scenario.model, ndim, _source_kind(scenario), directions))
    return time.perf_counter() - start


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
    done = threading.Event()
    said = threading.Event()
    start = time.perf_counter()

    def notice() -> None:
        if not done.wait(after):
            said.set()
            say("compiling kernels (once per machine) ...")

    timer = threading.Thread(target=notice, daemon=True)
    timer.start()
    try:
        yield
    finally:
        done.set()
        timer.join()
        if said.is_set():
            say(f"compiled in {time.perf_counter() - start:.1f} s; later runs load them")
