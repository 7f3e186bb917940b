"""Run several models on one scenario and show the differences side by side.

``compare(scenario, ["hk", "modified", "discrete"], out="results")`` runs each model on the same
scenario file, writes one netCDF per model (``<scenario>-<model>.nc``) and one figure
(``<scenario>-compare.png``): the profiles of ``u + v`` (and ``u``) at a few times per model, and
``max(u+v)`` against time for all of them, where a geyser (Section 2) shows as a curve rising
above its initial value. The command line's ``grainflow compare`` is a thin layer over this.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from grainflow.errors import ScenarioError
from grainflow.scenarios import Scenario
from grainflow.viz.compare import plot_comparison

__all__ = ["check_runnable", "compare", "comparison_rows", "parse_models", "plot_comparison"]


def parse_models(text: str | Sequence[str], option: str = "--models") -> list[str]:
    """Model names from ``"a,b,c"`` (or a list), checked against the registry.

    ``option`` is the command-line option the names came from, for the messages.

    Raises
    ------
    ScenarioError
        For an empty list, an unknown name or a repeated name (one line).
    """
    from grainflow.models import MODELS

    items = text.split(",") if isinstance(text, str) else list(text)
    names = [m.strip() for m in items if m.strip()]
    if not names:
        raise ScenarioError(f"{option}: give at least one model, e.g. {option} hk,modified")
    for m in names:
        if m not in MODELS:
            raise ScenarioError(f"{option}: unknown model {m!r} "
                                f"(available: {', '.join(MODELS)})")
    repeated = sorted({m for m in names if names.count(m) > 1})
    if repeated:
        raise ScenarioError(f"{option}: {', '.join(repeated)} given more than once")
    return names


def check_runnable(scenarios: Mapping[str, Scenario]) -> None:
    """Build every model on its grid once, so a bad combination fails before anything runs.

    Raises
    ------
    ScenarioError
        If the table is not 1-D (the comparison figure draws profiles) or a model refuses it.
    """
    from grainflow.models import MODELS

    for m, sc in scenarios.items():
        if getattr(sc.grid, "ndim", 1) != 1:
            raise ScenarioError(f"{sc.origin}: compare draws 1-D tables only")
        MODELS[m](sc.params, sc.grid)


def result_path(out: str | Path, scenario_name: str, model: str) -> Path:
    """Where :func:`compare` writes the result of ``model``."""
    return Path(out) / f"{scenario_name}-{model}.nc"


def figure_path(out: str | Path, scenario_name: str) -> Path:
    """Where :func:`compare` writes the comparison figure."""
    return Path(out) / f"{scenario_name}-compare.png"


def compare(
    scenario: Scenario | str | Path,
    models: str | Sequence[str],
    out: str | Path | None = None,
    *,
    frames: int = 4,
    on_result: Callable[[str, Any], None] | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run every model of ``models`` on ``scenario``; optionally write the results and figure.

    Parameters
    ----------
    scenario
        A scenario, or the path of a scenario file.
    models
        Registered model names, as a list or ``"a,b,c"``.
    out
        Folder for ``<name>-<model>.nc`` and ``<name>-compare.png``; nothing is written if
        ``None``.
    frames
        How many saved times the profile panels draw.
    on_result
        Called with ``(model, dataset)`` after each run.
    overwrite
        Replace results that exist in ``out``; without it, an existing one is refused before
        anything runs.

    Returns
    -------
    dict
        The datasets by model name, in the order given.
    """
    from grainflow.many.workflows import run_models
    from grainflow.run.outputs import refuse_existing

    if not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    names = parse_models(models)
    scenarios = {m: scenario.with_overrides({"model.name": m}) for m in names}
    check_runnable(scenarios)
    paths = {m: None if out is None else result_path(out, scenario.name, m) for m in names}
    for path in paths.values():
        if path is not None:
            refuse_existing(path, resume=False, overwrite=overwrite)
    results = run_models(
        scenarios, paths, overwrite=overwrite,
        on_result=None if on_result is None else lambda m, ds, path: on_result(m, ds))
    if out is not None:
        plot_comparison(results, figure_path(out, scenario.name), title=scenario.title,
                        frames=frames)
    return results


def comparison_rows(results: Mapping[str, Any]) -> list[str]:
    """A small table, one line per model: overshoot of max(u+v), max slope, ledger, status."""
    from grainflow.diagnostics import summary

    lines = [f"{'model':24s} {'overshoot':>11s} {'max slope':>10s} {'max|ledger|':>11s}  status"]
    for m, ds in results.items():
        s = summary(ds)
        lines.append(f"{m:24s} {s['overshoot']:11.4g} {s['max_slope']:10.4g} "
                     f"{s['ledger_error']:11.3g}  {s['status']}")
    return lines


