"""The figure of several models on one scenario (:func:`grainflow.many.compare.compare`): a
profile panel per model, then ``max(u+v)`` against time for all of them, where a geyser
(Section 2) shows as a curve rising above its initial value."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.viz.common import agg, distinct_frames, pick_frames, save_figure, styled
from grainflow.viz.labels import axis_label, typeset
from grainflow.viz.profiles import model_style

__all__ = ["plot_comparison"]


@styled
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
        How many saved times each profile panel draws (the same times for every model; a
        time at which no model changed since the one before is left out).

    Notes
    -----
    Every profile panel has the same height axis, so the models can be compared at a glance.
    """
    plt = agg()
    names = list(results)
    cols = len(names)
    width = max(4.2 * cols, 7.0)
    fig = plt.figure(figsize=(width, 7.4))
    grid = fig.add_gridspec(2, cols, height_ratios=[1.6, 1.0], hspace=0.38, wspace=0.12,
                            top=0.9)
    cmap = plt.get_cmap("viridis")
    top = max(float((ds["u"] + ds["v"]).max()) for ds in results.values())
    picks_t = _shown_times(results, frames)
    first_ax = None
    for c, m in enumerate(names):
        ax = fig.add_subplot(grid[0, c], sharex=first_ax, sharey=first_ax)
        first_ax = first_ax or ax
        _profile_panel(ax, m, results[m], picks_t, cmap)
        if c == 0:
            ax.set_ylabel(axis_label("u", results[m], "height (solid: u+v, dashed: u)"))
            handles, labels = ax.get_legend_handles_labels()
            fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.035),
                       ncol=min(len(labels), max(3, int(width / 1.6))), frameon=False)
        else:
            ax.tick_params(labelleft=False)
    if first_ax is not None:
        first_ax.set_ylim(0, 1.08 * top if top > 0 else 1.0)
    _max_height_panel(fig.add_subplot(grid[1, :]), results)
    if title:
        fig.suptitle(title, y=0.985)
    return save_figure(fig, path)


def _shown_times(results: Mapping[str, Any], frames: int) -> np.ndarray:
    """``frames`` saved times of the first model, with the top of the largest geyser."""
    ref_times = next(iter(results.values()))["time"].values
    picks_t = ref_times[pick_frames(ref_times, frames)]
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
    return _changing(results, picks_t)


def _changing(results: Mapping[str, Any], picks_t: np.ndarray) -> np.ndarray:
    """The times of ``picks_t`` at which some model differs from the time shown before."""
    keep = np.zeros(picks_t.size, dtype=bool)
    for ds in results.values():
        times = ds["time"].values
        idx = [int(np.argmin(np.abs(times - t))) for t in picks_t]
        groups = distinct_frames([ds["u"].values, ds["v"].values], idx)
        starts = {g[0] for g in groups}
        seen: set[int] = set()
        for k, i in enumerate(idx):
            if i in starts and i not in seen:
                keep[k] = True
                seen.add(i)
    return picks_t[keep]


def _profile_panel(ax: Any, m: str, ds: Any, picks_t: np.ndarray, cmap: Any) -> None:
    """The growth of ``u`` and the profiles of ``u``, ``u+v`` at the shown times of model ``m``."""
    x = ds["x"].values
    times = ds["time"].values
    u_first, u_last = ds["u"].values[0], ds["u"].values[-1]
    ax.fill_between(x, 0, u_first, color="tan", alpha=0.45, lw=0, label="$u$ at $t$ = 0")
    ax.fill_between(x, u_first, u_last, where=u_last > u_first, color="sienna", alpha=0.7,
                    lw=0, label=f"$u$ grown by $t$ = {times[-1]:.3g}")
    for k, t in enumerate(picks_t):
        i = int(np.argmin(np.abs(times - t)))
        color = cmap(0.9 * k / max(1, len(picks_t) - 1))
        u = ds["u"].values[i]
        h = u + ds["v"].values[i]
        ax.plot(x, u, color=color, lw=1.0, ls="--")
        ax.plot(x, h, color=color, lw=1.5, label=f"$u+v$, $t$ = {times[i]:.3g}")
    h0 = float(ds["max_height"].values[0])
    ax.axhline(h0, color="0.4", lw=0.7, ls=":")
    over = float(ds["max_height"].values.max()) - h0
    scale = max(h0, 1e-300)
    rose = (f"max($u+v$) rose by {over:.3g}" if over > 1e-12 * scale
            else "max($u+v$) never rose")
    if float(ds["inflow"].values[-1]) > 0:
        rose += " (poured)"
    ax.set_title(f"{m}\n{rose}")
    ax.set_xlabel(axis_label("x", ds))


def _max_height_panel(ax2: Any, results: Mapping[str, Any]) -> None:
    """``max(u+v)`` against time for every model, with the initial levels dotted."""
    for k, (m, ds) in enumerate(results.items()):
        # distinct dashes and widths, so that models with the same curve stay visible
        ax2.plot(ds["time"].values, ds["max_height"].values, label=m, **model_style(k))
    h0s = {round(float(ds["max_height"].values[0]), 12) for ds in results.values()}
    for h0 in h0s:
        ax2.axhline(h0, color="0.4", lw=0.7, ls=":")
    first = next(iter(results.values()), None)
    ax2.set_xlabel(axis_label("time", first))
    ax2.set_ylabel(axis_label("max_height", first))
    ax2.legend(loc="best", title=typeset("dotted: initial max(u+v)"))
