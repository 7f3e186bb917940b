"""Figures of results: profiles of the layers, the paper's figure layout, and animations.

Axis labels come from the field table in :mod:`grainflow.fields`, typeset by
:func:`grainflow.viz.labels.axis_label`. Figures are written with the non-interactive Agg
backend, in the house style, atomically (a half-written image or animation is never left
behind). Frames that look alike (:func:`~grainflow.viz.common.distinct_frames`) are drawn once.

* :func:`plot_profiles` -- a panel per result on shared axes: u and u+v at a few times; then the
  mass of every result on one axis and the rise of max(u+v) on another.
* :func:`plot_paper_figure` -- the layout of Figs. 9-14 of the paper: two panels a row, one
  panel per saved time (t = 0, 0.5, 1, 2, 3, 4 by default), the standing layer filled and the
  rolling layer drawn on top of it, and below each the rolling layer at its own scale.
* :func:`draw_layers`, :func:`draw_rolling_strip`, :func:`draw_profiles` -- the same drawings
  into a given ``Axes``, for figures of one's own.
* :func:`animate` -- every saved frame of a run, as a GIF (Pillow) or an MP4 (ffmpeg), drawn
  by :mod:`grainflow.viz.animation`.

The helpers every figure shares are in :mod:`grainflow.viz.common`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.viz.common import (
    agg,
    animation_formats,
    distinct_frames,
    first_busy,
    group_title,
    heading,
    pick_frames,
    save_figure,
    styled,
)
from grainflow.viz.labels import axis_label

__all__ = [
    "PAPER_TIMES",
    "animate",
    "animation_formats",
    "draw_layers",
    "draw_profiles",
    "draw_rolling_strip",
    "model_style",
    "pick_times",
    "plot_growth",
    "plot_paper_figure",
    "plot_profiles",
    "save_figure",
    "shown_groups",
]

#: The saved times of the paper's Figs. 9-14 (Section 7).
PAPER_TIMES: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0)

_U_COLOR = "#c8a46e"  # sand
_U_EDGE = "#7a5c2e"
_V_COLOR = "#d62728"  # the rolling layer, on top


#: Line styles that keep equal curves of several models visible (dashes over a wider line).
_MODEL_STYLES: tuple[dict[str, Any], ...] = (
    {"ls": "-", "lw": 2.6, "alpha": 0.75},
    {"ls": "--", "lw": 1.7},
    {"ls": "-.", "lw": 1.3},
    {"ls": ":", "lw": 1.5},
)


def model_style(k: int) -> dict[str, Any]:
    """The colour, dashes and width of the ``k``-th model in a figure of several."""
    return {"color": f"C{k % 8}", **_MODEL_STYLES[k % len(_MODEL_STYLES)]}


def shown_groups(ds: Any, picks: Sequence[int]) -> list[list[int]]:
    """``picks`` grouped by likeness of ``u`` and ``v``
    (:func:`~grainflow.viz.common.distinct_frames`): one panel or curve per group."""
    return distinct_frames([ds["u"].values, ds["v"].values], picks)


def draw_profiles(ax: Any, ds: Any, groups: Sequence[Sequence[int]], cmap: Any,
                  t_range: tuple[float, float]) -> None:
    """``u`` (dashed) and ``u + v`` (solid) of the first frame of each group into ``ax``,
    coloured by time over ``t_range`` (the same colour is the same time in every panel), the
    last one's ``u`` filled."""
    x = ds["x"].values
    times = ds["time"].values
    span = (t_range[1] - t_range[0]) or 1.0
    for k, group in enumerate(groups):
        i = group[0]
        color = cmap(0.9 * (float(times[i]) - t_range[0]) / span)
        u = ds["u"].values[i]
        h = u + ds["v"].values[i]
        if k == len(groups) - 1:
            ax.fill_between(x, 0, u, color=_U_COLOR, alpha=0.6, lw=0,
                            label=f"$u$, {group_title(times, group)}")
        ax.plot(x, u, color=color, lw=1.0, ls="--")
        ax.plot(x, h, color=color, lw=1.4, label=f"$u+v$, {group_title(times, group)}")
    ax.set_xlim(float(x[0]), float(x[-1]))


@styled
def plot_profiles(results: Sequence[Any], path: str | Path, title: str = "",
                  frames: int = 5) -> Path:
    """A profile panel per result on shared axes, then the mass and the overshoot of
    ``max(u+v)`` of all of them, each on one axis.

    Parameters
    ----------
    results
        Datasets from :func:`grainflow.simulate` (1-D).
    path
        Figure file to write.
    title
        Figure title.
    frames
        How many saved times to draw (frames alike are drawn once).
    """
    plt = agg()
    cols = max(1, len(results))
    fig = plt.figure(figsize=(max(4.6 * cols, 8.0) + 1.6, 6.6), layout="constrained")
    grid = fig.add_gridspec(2, 2 * cols, height_ratios=[1.7, 1.0])
    cmap = plt.get_cmap("viridis")
    starts = [float(ds["time"].values[0]) for ds in results]
    ends = [float(ds["time"].values[-1]) for ds in results]
    t_range = (min(starts, default=0.0), max(ends, default=1.0))
    first = None
    for c, ds in enumerate(results):
        ax = fig.add_subplot(grid[0, 2 * c:2 * c + 2], sharex=first, sharey=first)
        first = first or ax
        start = first_busy([ds["u"].values, ds["v"].values])
        groups = shown_groups(ds, [start + j for j in
                                   pick_frames(ds["time"].values[start:], frames)])
        draw_profiles(ax, ds, groups, cmap, t_range)
        ax.set_title(heading(ds, "", width=40))
        ax.set_xlabel(axis_label("x", ds))
        if c == 0:
            ax.set_ylabel(axis_label("u", ds, "height (dashed: u, solid: u+v)"))
        else:
            ax.tick_params(labelleft=False)
        ax.legend(loc="upper right")
    if first is not None:
        top = max(float((ds["u"] + ds["v"]).max()) for ds in results)
        first.set_ylim(0.0, 1.1 * top if top > 0 else 1.0)
    mass = fig.add_subplot(grid[1, :cols])
    over = fig.add_subplot(grid[1, cols:], sharex=mass)
    for k, ds in enumerate(results):
        t = ds["time"].values
        name = str(ds.attrs.get("model", k))
        mass.plot(t, ds["mass"].values, label=name, **model_style(k))
        h = ds["max_height"].values
        over.plot(t, h - h[0], label=name, **model_style(k))
    mass.set_ylabel(axis_label("mass", results[0] if results else None))
    over.set_ylabel(axis_label("max_height", results[0] if results else None,
                               "rise of max(u+v) since t = 0"))
    for a in (mass, over):
        a.set_xlabel(axis_label("time", results[0] if results else None))
        a.legend(loc="best")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def pick_times(times: np.ndarray, wanted: Sequence[float] | None = None) -> list[int]:
    """Indices of the saved frames nearest to the ``wanted`` times (default :data:`PAPER_TIMES`).

    Times beyond the last saved one are dropped, and so are repeats; if none of the wanted times
    falls within the run, six frames evenly spread over the run are used instead.
    """
    times = np.asarray(times, dtype=float)
    if times.size == 0:
        return []
    wanted = PAPER_TIMES if wanted is None else tuple(wanted)
    t_end = float(times[-1])
    tol = 1e-9 * max(1.0, abs(t_end))
    picks: list[int] = []
    for t in wanted:
        if t > t_end + tol:
            continue
        i = int(np.argmin(np.abs(times - t)))
        if i not in picks:
            picks.append(i)
    return picks or pick_frames(times, 6)


def draw_layers(ax: Any, x: np.ndarray, u: np.ndarray, v: np.ndarray, *,
                legend: bool = False) -> None:
    """The standing layer ``u`` filled from the table up and the rolling layer drawn on top of
    it, from ``u`` to ``u + v``, into ``ax``."""
    h = u + v
    ax.fill_between(x, 0.0, u, color=_U_COLOR, lw=0, label="standing layer $u$")
    ax.plot(x, u, color=_U_EDGE, lw=0.8)
    ax.fill_between(x, u, h, where=v > 0, color=_V_COLOR, lw=0, interpolate=True,
                    label="rolling layer $v$ (on top of $u$)")
    # the top of the rolling layer where there is one (elsewhere it is the top of u)
    thick = v > 1e-3 * float(h.max(initial=0.0))  # thinner is less than a pixel
    rolling = np.convolve(thick, np.ones(3), mode="same").astype(bool)
    ax.plot(x, np.where(rolling, h, np.nan), color=_V_COLOR, lw=0.9)
    if legend:
        ax.legend(loc="upper right")


def draw_rolling_strip(ax: Any, x: np.ndarray, v: np.ndarray, floor: float = 0.0) -> None:
    """The rolling layer ``v`` alone into ``ax``, at its own scale (0 to its maximum, but no
    less than ``floor``), with its maximum written in the corner: ``v`` is often a hundredth of
    ``u``, invisible above it."""
    ax.fill_between(x, 0.0, v, color=_V_COLOR, alpha=0.35, lw=0)
    ax.plot(x, v, color=_V_COLOR, lw=0.9)
    top = max(float(v.max(initial=0.0)), floor)
    ax.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)
    ax.text(0.99, 0.93, f"max $v$ = {float(v.max(initial=0.0)):.3g}", transform=ax.transAxes,
            fontsize=7, va="top", ha="right")


def _layer_limits(ds: Any) -> tuple[float, float]:
    h = (ds["u"].values + ds["v"].values)
    top = float(np.nanmax(h)) if h.size else 1.0
    return 0.0, (top if top > 0 else 1.0) * 1.12


@styled
def plot_paper_figure(ds: Any, path: str | Path, times: Sequence[float] | None = None,
                      title: str = "") -> Path:
    """The layout of the paper's Figs. 9-14: the layers at a few times, two panels a row, each
    with the rolling layer at its own scale below it.

    Parameters
    ----------
    ds
        A 1-D result of :func:`grainflow.simulate`.
    path
        Figure file to write (``.png``, ``.pdf``, ``.svg``).
    times
        Times to show, one panel each; the nearest saved frame is drawn and its time is written
        in the panel's title. Default :data:`PAPER_TIMES` (t = 0, 0.5, 1, 2, 3, 4). Frames
        alike (:func:`~grainflow.viz.common.distinct_frames`) share one panel, titled with
        all their times.
    title
        Figure title; the model and its parameters are appended.

    Notes
    -----
    In each panel the standing layer ``u`` is filled from the table up and the rolling layer
    is drawn on top of it, from ``u`` to ``u + v``, in a second colour; below it a strip shows
    ``v`` alone at its own scale (but no finer than a thousandth of the largest ``v`` shown,
    so that round-off is not blown up), since a thin rolling layer is hard to see at the scale
    of the pile. The paper shows (Section 7)
    the initial configuration on the left of Figs. 9 and 12.
    """
    plt = agg()
    groups = shown_groups(ds, pick_times(ds["time"].values, times))
    rows = max(1, (len(groups) + 1) // 2)
    fig = plt.figure(figsize=(9.0, 3.0 * rows + 0.5), layout="constrained")
    grid = fig.add_gridspec(2 * rows, 2, height_ratios=[3.0, 1.0] * rows)
    x = ds["x"].values
    times_all = ds["time"].values
    ylim = _layer_limits(ds)
    v_top = max((float(ds["v"].values[g[0]].max()) for g in groups), default=0.0)
    first = None
    for k, group in enumerate(groups):
        r, c = divmod(k, 2)
        ax = fig.add_subplot(grid[2 * r, c], sharex=first, sharey=first)
        strip = fig.add_subplot(grid[2 * r + 1, c], sharex=ax)
        first = first or ax
        i = group[0]
        u, v = ds["u"].values[i], ds["v"].values[i]
        draw_layers(ax, x, u, v, legend=k == 0)
        draw_rolling_strip(strip, x, v, floor=1e-3 * v_top)
        ax.set_title(group_title(times_all, group))
        ax.set_ylim(*ylim)
        ax.set_xlim(float(x[0]), float(x[-1]))
        ax.tick_params(labelbottom=False)
        if c == 0:
            ax.set_ylabel(axis_label("u", ds, "height"))
            strip.set_ylabel(axis_label("v", ds, "v"))
        else:
            ax.tick_params(labelleft=False)
        if k >= len(groups) - 2:
            strip.set_xlabel(axis_label("x", ds))
    fig.suptitle(heading(ds, title))
    return save_figure(fig, path)


@styled
def plot_growth(results: Sequence[Any], path: str | Path, times: Sequence[float] | None = None,
                title: str = "") -> Path:
    """Where the standing layer grew: ``u(t) - u(0)`` at a few times, one panel per result.

    Parameters
    ----------
    results
        1-D results of :func:`grainflow.simulate` (for instance one per model).
    path
        Figure file to write.
    times
        Times to draw (nearest saved frames); default :data:`PAPER_TIMES`.
    title
        Figure title.

    Notes
    -----
    The deposit is often thin next to the pile (a rolling layer of 0.01 on a pile of 0.25), so
    the paper-like figure hides it; this one shows it at its own scale. By Property 5.4 every
    curve lies above the previous one.
    """
    plt = agg()
    cols = max(1, len(results))
    fig, axes = plt.subplots(1, cols, figsize=(4.6 * cols, 3.2), squeeze=False, sharey=True)
    cmap = plt.get_cmap("viridis")
    for c, ds in enumerate(results):
        ax = axes[0, c]
        x = ds["x"].values
        u = ds["u"].values
        picks = [i for i in pick_times(ds["time"].values, times) if i != 0]
        groups = distinct_frames([u], picks)
        for k, group in enumerate(groups):
            i = group[0]
            ax.plot(x, u[i] - u[0], color=cmap(0.9 * k / max(1, len(groups) - 1)), lw=1.2,
                    label=group_title(ds["time"].values, group))
        ax.set_title(heading(ds, "", width=40))
        ax.set_xlabel(axis_label("x", ds))
        if c == 0:
            ax.set_ylabel(axis_label("u", ds, "growth of the standing layer u(t) - u(0)"))
        ax.legend()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def animate(ds: Any, path: str | Path, title: str = "", fps: float | None = None,
            size: tuple[int, int] | None = None) -> Path:
    """Animate every saved frame of a 1-D run (:func:`grainflow.viz.animation.animate_profiles`
    at ``fps`` frames a second and ``size`` pixels; default at least 3 s long)."""
    from grainflow.playback import Playback
    from grainflow.viz.animation import animate_profiles

    return animate_profiles(ds, path, title, Playback(fps, size))
