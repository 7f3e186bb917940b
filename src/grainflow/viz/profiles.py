"""Figures of results: profiles of the layers, the paper's figure layout, and animations.

Axis labels come from the field table in :mod:`grainflow.fields`. Figures are written with the
non-interactive Agg backend, atomically (a half-written image or animation is never left
behind).

* :func:`plot_profiles` -- one column per result: u and u+v at a few times, max(u+v) and mass.
* :func:`plot_paper_figure` -- the layout of Figs. 9-14 of the paper: two panels a row, one
  panel per saved time (t = 0, 0.5, 1, 2, 3, 4 by default), the standing layer filled and the
  rolling layer drawn on top of it.
* :func:`animate` -- every saved frame of a run, as a GIF (Pillow) or an MP4 (ffmpeg), drawn
  by :mod:`grainflow.viz.animation`.

The helpers every figure shares are in :mod:`grainflow.viz.common`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.fields import label
from grainflow.viz.common import (
    agg,
    animation_formats,
    heading,
    pick_frames,
    save_figure,
)

__all__ = [
    "PAPER_TIMES",
    "animate",
    "animation_formats",
    "pick_times",
    "plot_growth",
    "plot_paper_figure",
    "plot_profiles",
    "save_figure",
]

#: The saved times of the paper's Figs. 9-14 (Section 7).
PAPER_TIMES: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0)

_U_COLOR = "#c8a46e"  # sand
_U_EDGE = "#7a5c2e"
_V_COLOR = "#d62728"  # the rolling layer, on top


def plot_profiles(results: Sequence[Any], path: str | Path, title: str = "",
                  frames: int = 5) -> Path:
    """One column per result: u (filled) and u+v at a few times, then max(u+v) and mass.

    Parameters
    ----------
    results
        Datasets from :func:`grainflow.simulate` (1-D).
    path
        Figure file to write.
    title
        Figure title.
    frames
        How many saved times to draw.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = len(results)
    fig, axes = plt.subplots(2, cols, figsize=(5.2 * cols, 6.4), squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1]})
    cmap = plt.get_cmap("viridis")
    for c, ds in enumerate(results):
        ax, ax2 = axes[0, c], axes[1, c]
        x = ds["x"].values
        times = ds["time"].values
        picks = pick_frames(times, frames)
        for k, i in enumerate(picks):
            color = cmap(k / max(1, len(picks) - 1))
            u = ds["u"].values[i]
            h = u + ds["v"].values[i]
            if k == len(picks) - 1:
                ax.fill_between(x, 0, u, color="tan", alpha=0.6, label=f"u, t={times[i]:.3g}")
            ax.plot(x, u, color=color, lw=1.0, ls="--")
            ax.plot(x, h, color=color, lw=1.4, label=f"u+v, t={times[i]:.3g}")
        ax.set_title(f"{ds.attrs.get('model', '')}")
        ax.set_xlabel(label("x"))
        ax.set_ylabel("height [L] (dashed: u, solid: u+v)")
        ax.legend(fontsize=7, loc="upper right")
        ax2.plot(times, ds["max_height"].values, label=label("max_height"))
        ax2.set_xlabel(label("time"))
        ax2.set_ylabel(label("max_height"))
        ax3 = ax2.twinx()
        ax3.plot(times, ds["mass"].values, color="C1", ls=":", label=label("mass"))
        ax3.set_ylabel(label("mass"), color="C1")
        ax2.legend(fontsize=7, loc="lower left")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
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


def _draw_layers(ax: Any, x: np.ndarray, u: np.ndarray, v: np.ndarray, *, legend: bool) -> None:
    h = u + v
    ax.fill_between(x, 0.0, u, color=_U_COLOR, lw=0, label="standing layer u")
    ax.plot(x, u, color=_U_EDGE, lw=0.8)
    ax.fill_between(x, u, h, where=v > 0, color=_V_COLOR, lw=0, interpolate=True,
                    label="rolling layer v (on top of u)")
    ax.plot(x, h, color=_V_COLOR, lw=0.9)
    if legend:
        ax.legend(fontsize=7, loc="upper right", framealpha=0.9)


def _layer_limits(ds: Any) -> tuple[float, float]:
    h = (ds["u"].values + ds["v"].values)
    top = float(np.nanmax(h)) if h.size else 1.0
    return 0.0, (top if top > 0 else 1.0) * 1.12


def plot_paper_figure(ds: Any, path: str | Path, times: Sequence[float] | None = None,
                      title: str = "") -> Path:
    """The layout of the paper's Figs. 9-14: the layers at a few times, two panels a row.

    Parameters
    ----------
    ds
        A 1-D result of :func:`grainflow.simulate`.
    path
        Figure file to write (``.png``, ``.pdf``, ``.svg``).
    times
        Times to show, one panel each; the nearest saved frame is drawn and its time is written
        in the panel's title. Default :data:`PAPER_TIMES` (t = 0, 0.5, 1, 2, 3, 4).
    title
        Figure title; the model and its parameters are appended.

    Notes
    -----
    In each panel the standing layer ``u`` is filled from the table up and the rolling layer
    is drawn on top of it, from ``u`` to ``u + v``, in a second colour; the panel's corner
    gives ``max v`` of that frame, since a thin rolling layer is hard to see at the scale of the
    pile. The paper shows (Section 7) the initial configuration on the left of Figs. 9 and 12.
    """
    plt = agg()
    picks = pick_times(ds["time"].values, times)
    rows = max(1, (len(picks) + 1) // 2)
    fig, axes = plt.subplots(rows, 2, figsize=(9.0, 2.55 * rows + 0.5), squeeze=False,
                             sharex=True, sharey=True)
    x = ds["x"].values
    ylim = _layer_limits(ds)
    for k, ax in enumerate(axes.flat):
        if k >= len(picks):
            ax.set_visible(False)
            continue
        i = picks[k]
        u, v = ds["u"].values[i], ds["v"].values[i]
        _draw_layers(ax, x, u, v, legend=k == 0)
        ax.set_title(f"t = {float(ds['time'].values[i]):.3g}", fontsize=9)
        ax.text(0.02, 0.95, f"max v = {float(v.max()):.3g}", transform=ax.transAxes,
                fontsize=7, va="top")
        ax.set_ylim(*ylim)
        ax.set_xlim(float(x[0]), float(x[-1]))
        if k % 2 == 0:
            ax.set_ylabel("height [L]")
        if k >= len(picks) - 2:
            ax.set_xlabel(label("x"))
            ax.xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(heading(ds, title), fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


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
        picks = pick_times(ds["time"].values, times)
        for k, i in enumerate(picks):
            if i == 0:
                continue
            ax.plot(x, u[i] - u[0], color=cmap(k / max(1, len(picks) - 1)), lw=1.2,
                    label=f"t = {float(ds['time'].values[i]):.3g}")
        ax.set_title(heading(ds, ""), fontsize=9)
        ax.set_xlabel(label("x"))
        ax.grid(True, lw=0.3)
        if c == 0:
            ax.set_ylabel("growth of the standing layer u(t) - u(0) [L]", fontsize=8)
            ax.legend(fontsize=7)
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
