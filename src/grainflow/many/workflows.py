"""Run several models on one scenario, write each result, and draw the figures that fit the
table: profiles of 1-D results, shaded maps of 2-D ones.

The command line's ``example``, ``demo`` and ``compare``, and
:func:`grainflow.many.compare.compare`, are this one workflow with their own files and
figures: :func:`run_models` runs the models (through
:func:`grainflow.run.simulation.simulate`, or the caller's own ``run``),
:func:`result_figures` and :func:`animation` pick the figure by the result's dimension, and
:func:`example_figures` adds what ``grainflow example`` writes per model.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from grainflow.playback import Playback
from grainflow.scenarios import Scenario

__all__ = [
    "animation", "example_figures", "growth_figure", "map_outlines", "result_figures",
    "run_models",
]

#: ``run(scenario, path, label) -> dataset``: how one model's run is made and written.
RunOne = Callable[[Scenario, "Path | None", str], Any]


def run_models(scenarios: Mapping[str, Scenario], paths: Mapping[str, Path | None],
               run: RunOne | None = None,
               on_result: Callable[[str, Any, Path | None], None] | None = None,
               overwrite: bool = False) -> dict[str, Any]:
    """Run each model's scenario in order, writing its result to ``paths[model]``.

    ``run`` makes one run (default: :func:`~grainflow.run.simulation.simulate` with ``out``
    and ``overwrite``); ``on_result(model, dataset, path)`` is called after each. Returns the
    datasets by model name, in the order given.
    """
    if run is None:
        from grainflow.run.simulation import simulate

        def run(sc: Scenario, path: Path | None, label: str) -> Any:
            return simulate(sc, out=path, overwrite=overwrite)

    results: dict[str, Any] = {}
    for m, sc in scenarios.items():
        ds = run(sc, paths[m], m)
        results[m] = ds
        if on_result is not None:
            on_result(m, ds, paths[m])
    return results


def map_outlines(ds: Any) -> Any:
    """The table's edge, walls and source footprint of a 2-D result
    (:class:`grainflow.viz.relief.Outlines`), rebuilt from the scenario it records; ``None``
    when the scenario cannot be rebuilt (a table or source read from a file that has moved).

    The footprint is where the source pours at any saved time of the run.
    """
    import numpy as np

    from grainflow.errors import ScenarioError
    from grainflow.viz.relief import Outlines

    text = ds.attrs.get("scenario")
    if not text:
        return None
    try:
        sc = Scenario.from_text(str(text), name=str(ds.attrs.get("scenario_name", "scenario")))
        grid = sc.grid
        walls = np.asarray(grid.wall_mask)  # type: ignore[union-attr]
        table = np.asarray(grid.active) | walls  # type: ignore[union-attr]
        if table.shape != ds["u"].shape[1:]:
            return None
        source = sc.source()
        times = ds["time"].values if source.time_dependent else [0.0]
        pours = np.zeros(table.shape, dtype=bool)
        for t in times:
            pours |= np.asarray(source.at(float(t))) > 0
    except (ScenarioError, OSError, ValueError):
        return None
    return Outlines(table=table, walls=walls, source=pours & table)


def result_figures(results: Sequence[Any], path: Path, title: str) -> list[Path]:
    """The figure of ``results``: profiles in 1-D; maps of u and v with their sections in
    2-D (one figure per result, ``NAME-MODEL.png`` when there are several)."""
    from grainflow.viz.maps import is_2d, plot_maps

    if not any(is_2d(ds) for ds in results):
        from grainflow.viz.profiles import plot_profiles

        return [plot_profiles(results, path, title=title)]
    if len(results) == 1:
        return [plot_maps(results[0], path, title=title, outlines=map_outlines(results[0]))]
    return [
        plot_maps(ds, path.with_name(f"{path.stem}-{ds.attrs.get('model', k)}{path.suffix}"),
                  title=title, outlines=map_outlines(ds))
        for k, ds in enumerate(results)
    ]


def animation(ds: Any, path: Path, title: str, playback: Playback | None = None) -> Path:
    """An animation of every saved frame of ``ds`` (2-D maps, or 1-D profiles) at the rate and
    size of ``playback``; a ``ValueError`` for a format this machine cannot write."""
    from grainflow.viz.animation import animate

    return animate(ds, path, title=title, playback=playback)


def example_figures(ds: Any, out: Path, name: str, model: str, title: str,
                    playback: Playback | None = None) -> Iterator[Path]:
    """What ``grainflow example`` writes per model, each file as it is written: the paper's
    layout (1-D results) and an animation of the whole run in every format this machine
    writes (at the rate and size of ``playback``)."""
    from grainflow.viz.maps import is_2d
    from grainflow.viz.profiles import animation_formats, plot_paper_figure

    if not is_2d(ds):
        yield plot_paper_figure(ds, out / f"{name}-{model}-paper.png", title=title)
    for fmt in animation_formats():
        yield animation(ds, out / f"{name}-{model}.{fmt}", title, playback)


def growth_figure(results: Sequence[Any], path: Path, title: str) -> Path | None:
    """The growth of the standing layer of 1-D results (``None`` for 2-D ones)."""
    from grainflow.viz.maps import is_2d

    if any(is_2d(ds) for ds in results):
        return None
    from grainflow.viz.profiles import plot_growth

    return plot_growth(results, path, title=title)
