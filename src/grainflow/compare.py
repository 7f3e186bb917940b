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

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.fields import label
from grainflow.scenarios import Scenario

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
    from grainflow.run.outputs import refuse_existing
    from grainflow.run.simulation import simulate

    if not isinstance(scenario, Scenario):
        scenario = Scenario.from_toml(scenario)
    names = parse_models(models)
    scenarios = {m: scenario.with_overrides({"model.name": m}) for m in names}
    check_runnable(scenarios)
    paths = {m: None if out is None else result_path(out, scenario.name, m) for m in names}
    for path in paths.values():
        if path is not None:
            refuse_existing(path, resume=False, overwrite=overwrite)
    results: dict[str, Any] = {}
    for m, sc in scenarios.items():
        ds = simulate(sc, out=paths[m], overwrite=overwrite)
        results[m] = ds
        if on_result is not None:
            on_result(m, ds)
    if out is not None:
        plot_comparison(results, figure_path(out, scenario.name), title=_title(scenario),
                        frames=frames)
    return results


def _title(scenario: Scenario) -> str:
    meta = scenario.data.get("meta", {})
    return str(meta.get("title", scenario.name))


def comparison_rows(results: Mapping[str, Any]) -> list[str]:
    """A small table, one line per model: overshoot of max(u+v), max slope, ledger, status."""
    from grainflow.diagnostics import summary

    lines = [f"{'model':24s} {'overshoot':>11s} {'max slope':>10s} {'max|ledger|':>11s}  status"]
    for m, ds in results.items():
        s = summary(ds)
        lines.append(f"{m:24s} {s['overshoot']:11.4g} {s['max_slope']:10.4g} "
                     f"{s['ledger_error']:11.3g}  {s['status']}")
    return lines


def _pick(times: np.ndarray, count: int) -> list[int]:
    if times.size <= count:
        return list(range(times.size))
    return sorted({round(i) for i in np.linspace(0, times.size - 1, count)})


def plot_comparison(results: Mapping[str, Any], path: str | Path, title: str = "",
                    frames: int = 4) -> Path:
    """The comparison figure: a profile panel per model, then max(u+v) against time.

    Parameters
    ----------
    results
        Datasets by model name (1-D results of :func:`grainflow.simulate`).
    path
        Figure file to write (atomically).
    title
        Figure title.
    frames
        How many saved times each profile panel draws (the same times for every model).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from grainflow.plotting import save_figure

    names = list(results)
    cols = len(names)
    width = max(4.2 * cols, 7.0)
    fig = plt.figure(figsize=(width, 7.4))
    grid = fig.add_gridspec(2, cols, height_ratios=[1.6, 1.0], hspace=0.38, wspace=0.12,
                            top=0.9)
    cmap = plt.get_cmap("viridis")
    tops = {m: float((ds["u"] + ds["v"]).max()) for m, ds in results.items()}
    top = max(tops.values())
    # one height scale for all panels, unless one model dwarfs another (then each its own)
    shared = min(tops.values()) > 0.4 * top
    ref_times = results[names[0]]["time"].values
    picks_t = ref_times[_pick(ref_times, frames)]
    # also draw the frame where max(u+v) overshoots most (a geyser's top), if any model does
    peak_t, peak = None, 1e-12
    for ds in results.values():
        rise = ds["max_height"].values - ds["max_height"].values[0]
        if rise.size and float(rise.max()) > peak:
            peak, peak_t = float(rise.max()), float(ds["time"].values[int(rise.argmax())])
    if peak_t is not None and not np.isclose(picks_t, peak_t).any():
        if picks_t.size > 2:  # replace the nearest interior frame by the geyser's top
            k = 1 + int(np.argmin(np.abs(picks_t[1:-1] - peak_t)))
            picks_t[k] = peak_t
        else:
            picks_t = np.append(picks_t, peak_t)
        picks_t = np.sort(picks_t)
    first_ax = None
    for c, m in enumerate(names):
        ds = results[m]
        ax = fig.add_subplot(grid[0, c], sharey=first_ax if shared else None)
        first_ax = first_ax or ax
        x = ds["x"].values
        times = ds["time"].values
        u_first, u_last = ds["u"].values[0], ds["u"].values[-1]
        ax.fill_between(x, 0, u_first, color="tan", alpha=0.45, lw=0, label="u at t=0")
        ax.fill_between(x, u_first, u_last, where=u_last > u_first, color="sienna", alpha=0.7,
                        lw=0, label=f"u grown by t={times[-1]:.3g}")
        for k, t in enumerate(picks_t):
            i = int(np.argmin(np.abs(times - t)))
            color = cmap(0.9 * k / max(1, len(picks_t) - 1))
            u = ds["u"].values[i]
            h = u + ds["v"].values[i]
            ax.plot(x, u, color=color, lw=1.0, ls="--")
            ax.plot(x, h, color=color, lw=1.5, label=f"u+v, t={times[i]:.3g}")
        h0 = float(ds["max_height"].values[0])
        ax.axhline(h0, color="0.4", lw=0.7, ls=":")
        over = float(ds["max_height"].values.max()) - h0
        scale = max(h0, 1e-300)
        rose = f"max(u+v) rose by {over:.3g}" if over > 1e-12 * scale else "max(u+v) never rose"
        if float(ds["inflow"].values[-1]) > 0:
            rose += " (poured)"
        ax.set_title(f"{m}\n{rose}", fontsize=10)
        ax.set_xlabel(label("x"))
        if c == 0:
            ax.set_ylabel("height [L]  (solid: u+v, dashed: u)")
            handles, labels = ax.get_legend_handles_labels()
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.035),
                       ncol=min(len(labels), max(3, int(width / 1.6))), fontsize=8,
                       frameon=False)
        elif shared:
            ax.tick_params(labelleft=False)
        own = top if shared else tops[m]
        ax.set_ylim(0, 1.08 * own if own > 0 else 1.0)
    ax2 = fig.add_subplot(grid[1, :])
    styles = ("-", "--", "-.", ":")
    for k, m in enumerate(names):
        ds = results[m]
        # distinct dashes and widths, so that models with the same curve stay visible
        ax2.plot(ds["time"].values, ds["max_height"].values, color=f"C{k}",
                 ls=styles[k % len(styles)], lw=2.4 - 0.4 * (k % 4), label=m)
    h0s = {round(float(ds["max_height"].values[0]), 12) for ds in results.values()}
    for h0 in h0s:
        ax2.axhline(h0, color="0.4", lw=0.7, ls=":")
    ax2.set_xlabel(label("time"))
    ax2.set_ylabel(label("max_height"))
    ax2.legend(fontsize=8, loc="best", title="dotted: initial max(u+v)", title_fontsize=8)
    if title:
        fig.suptitle(title, y=0.985)
    return save_figure(fig, path)
