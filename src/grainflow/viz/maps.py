"""Figures of 2-D results: shaded height maps of the layers, sections, and animations.

* :func:`plot_maps` -- the standing layer ``u`` coloured by height under a hillshade, with
  contours, and the rolling layer ``v`` on a log scale, one column per chosen time with one
  colour scale per row, the table's edge, walls and source footprint as lines, and beside them
  the sections along x and the diagonal (the maps are drawn by :mod:`grainflow.viz.relief`).
* :func:`plot_sections` -- ``u`` along the x-axis and along the diagonal through a point, the
  measure of how far the four-direction pile is from round (docs/2d.md).
* :func:`animate_maps` -- every saved frame as a GIF (Pillow) or MP4 (ffmpeg), drawn by
  :mod:`grainflow.viz.animation`.

Written with the non-interactive Agg backend, atomically, through
:func:`grainflow.viz.common.save_figure`, in the house style; axis labels come from
:func:`grainflow.viz.labels.axis_label`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.viz.common import (
    agg,
    distinct_frames,
    first_busy,
    group_title,
    heading,
    local,
    pick_frames,
    save_figure,
    styled,
)
from grainflow.viz.labels import axis_label
from grainflow.viz.relief import (
    Outlines,
    contour_step,
    draw_elevation,
    draw_rolling,
    draw_section_lines,
    elevation_norm,
    outline_handles,
    rolling_norm,
    section_paths,
)

__all__ = [
    "Outlines", "animate_maps", "is_2d", "map_figure", "map_frames", "plot_maps",
    "plot_sections", "section_centre", "section_heights",
]


def is_2d(ds: Any) -> bool:
    """Whether a result is on a 2-D table (``u`` on ``(time, y, x)``)."""
    return tuple(ds["u"].dims) == ("time", "y", "x")


def _frames(times: np.ndarray, wanted: Sequence[float] | None, count: int) -> list[int]:
    if times.size == 0:
        return []
    if wanted:
        picks: list[int] = []
        for t in wanted:
            i = int(np.argmin(np.abs(times - t)))
            if i not in picks:
                picks.append(i)
        return picks
    return pick_frames(times, count)


@styled
def plot_maps(ds: Any, path: str | Path, times: Sequence[float] | None = None,
              title: str = "", frames: int = 4, outlines: Outlines | None = None,
              sections: bool = True, centre: tuple[float, float] | None = None) -> Path:
    """Maps of ``u`` (top row) and ``v`` (bottom row) at a few times, and their sections.

    Parameters
    ----------
    ds
        A 2-D result of :func:`grainflow.simulate`.
    path
        Figure file to write (``.png``, ``.pdf``, ``.svg``).
    times
        Times to show (the nearest saved frames); default ``frames`` times spread over the
        frames where something is on the table (a run that starts empty skips its empty
        first frames). Frames alike are shown once (:func:`~grainflow.viz.common.distinct_frames`).
    title
        Figure title; the model and its parameters are appended.
    frames
        How many frames to show when ``times`` is not given.
    outlines
        The table's edge, walls and source footprint
        (:class:`~grainflow.viz.relief.Outlines`); default the rectangle inside the edge nodes.
    sections
        Also draw ``u + v`` and ``v`` along the x-axis and the diagonal through ``centre``,
        beside the maps (the sections are dotted on the last map).
    centre
        The point the sections pass through; default :func:`section_centre`.

    Notes
    -----
    ``u`` is drawn by :func:`~grainflow.viz.relief.draw_elevation` on one linear scale for the
    row, with contours every fixed step (marked on the colour bar); ``v`` by
    :func:`~grainflow.viz.relief.draw_rolling` on one logarithmic scale over three decades
    below the run's largest ``v``; each panel prints its frame's maximum.
    """
    fig = map_figure(ds, times=times, title=title, frames=frames, outlines=outlines,
                     sections=sections, centre=centre)
    return save_figure(fig, path)


def map_frames(ds: Any, times: Sequence[float] | None = None, frames: int = 4
               ) -> list[list[int]]:
    """The frames :func:`plot_maps` shows, grouped by likeness (the first of each is drawn)."""
    t = ds["time"].values
    layers = [ds["u"].values, ds["v"].values]
    if times:
        picks = _frames(t, times, frames)
    else:
        start = first_busy(layers) if t.size else 0
        picks = [start + j for j in pick_frames(t[start:], frames)]
    return distinct_frames(layers, picks)


def section_centre(ds: Any, outlines: Outlines | None = None) -> tuple[float, float]:
    """Where the sections cross: the centre of the source's footprint, else of ``u + v`` in
    the last frame, else of the table."""
    x, y = ds["x"].values, ds["y"].values
    weight = None
    if outlines is not None and outlines.source is not None and outlines.source.any():
        weight = outlines.source.astype(float)
    elif ds.sizes["time"]:
        h = ds["u"].values[-1] + ds["v"].values[-1]
        weight = h if float(h.sum()) > 0 else None
    if weight is None:
        return float(x.mean()), float(y.mean())
    total = float(weight.sum())
    return (float((weight.sum(axis=0) * x).sum() / total),
            float((weight.sum(axis=1) * y).sum() / total))


@styled
def map_figure(ds: Any, times: Sequence[float] | None = None, title: str = "",
               frames: int = 4, outlines: Outlines | None = None, sections: bool = True,
               centre: tuple[float, float] | None = None) -> Any:
    """The figure of :func:`plot_maps`, drawn in the house style and not saved (for a caller
    that adds to it)."""
    plt = agg()
    ds = local(ds)
    groups = map_frames(ds, times, frames)
    cols = max(1, len(groups))
    x, y = ds["x"].values, ds["y"].values
    us, vs = ds["u"].values, ds["v"].values
    outlines = outlines or Outlines.rectangle(us.shape[1:])
    aspect = float(np.ptp(y) / np.ptp(x)) if np.ptp(x) > 0 else 1.0
    # a map at least 2 in high (room for its colour bar's label), at most 5 in wide
    high = float(np.clip(2.5 * aspect, 2.0, 4.0))
    wide = float(np.clip(high / aspect, 1.6, 5.0))
    fig = plt.figure(figsize=(wide * cols + (3.3 if sections else 0.0) + 1.2,
                              2 * (high + 0.45) + 0.7), layout="constrained")
    grid = fig.add_gridspec(2, cols + int(sections),
                            width_ratios=[1.0] * cols + ([1.45] if sections else []))
    first = fig.add_subplot(grid[0, 0])
    top = [first] + [fig.add_subplot(grid[0, c], sharex=first, sharey=first)
                     for c in range(1, cols)]
    bottom = [fig.add_subplot(grid[1, c], sharex=first, sharey=first) for c in range(cols)]
    u_norm = elevation_norm(float(us.max(initial=0.0)))
    v_norm = rolling_norm(float(vs.max(initial=0.0)))
    step = contour_step(float(u_norm.vmax))
    t = ds["time"].values
    colors = [f"C{k % 8}" for k in range(cols)]
    centre = centre or section_centre(ds, outlines)
    image = contours = v_image = None
    for c, group in enumerate(groups):
        i = group[0]
        image, drawn = draw_elevation(top[c], x, y, us[i], norm=u_norm, outlines=outlines,
                                      step=step)
        contours = drawn if drawn is not None else contours
        top[c].set_title(f"{group_title(t, group, _time_unit(ds))}\n"
                         f"max $u$ = {float(us[i].max()):.3g}",
                         color=colors[c])
        v_image = draw_rolling(bottom[c], x, y, vs[i], norm=v_norm, outlines=outlines)
        bottom[c].set_title(f"max $v$ = {float(vs[i].max()):.3g}")
        bottom[c].set_xlabel(axis_label("x", ds))
        top[c].tick_params(labelbottom=False)
        if c:
            top[c].tick_params(labelleft=False)
            bottom[c].tick_params(labelleft=False)
    first.set_ylabel(axis_label("y", ds))
    bottom[0].set_ylabel(axis_label("y", ds))
    if image is not None:
        bar = fig.colorbar(image, ax=top, shrink=0.92, label=axis_label("u", ds))
        if contours is not None:
            bar.add_lines(contours)
            bar.ax.set_title(f"contours\nevery {step:g}", fontsize=7)
        fig.colorbar(v_image, ax=bottom, shrink=0.92,
                     label=axis_label("v", ds) + " (log scale)")
    if sections and groups:
        draw_section_lines(top[-1], x, y, centre)
        _section_panels(fig.add_subplot(grid[0, cols]), fig.add_subplot(grid[1, cols]), ds,
                        [g[0] for g in groups], colors, centre)
    handles = outline_handles(outlines)
    if sections and groups:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="black", lw=0.9, ls=(0, (1, 1.5)),
                              label="sections (beside the maps)"))
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles),
                   frameon=False)
    fig.suptitle(heading(ds, title, width=None))
    return fig


def _time_unit(ds: Any) -> str:
    """The unit of time of a result with ``[units]`` (``"s"``), ``""`` for a nondimensional
    one."""
    units = str(ds["time"].attrs.get("units", "1")) if "time" in ds.variables else "1"
    return "" if units == "1" else units


def _section_panels(ax_h: Any, ax_v: Any, ds: Any, picks: Sequence[int], colors: Sequence[str],
                    centre: tuple[float, float]) -> None:
    """``u + v`` (``ax_h``) and ``v`` (``ax_v``) along the x-axis (solid) and the diagonal
    (dashed) through ``centre``, one colour per shown frame (its map's title colour)."""
    from matplotlib.lines import Line2D

    x, y = ds["x"].values, ds["y"].values
    us, vs = ds["u"].values, ds["v"].values
    paths = section_paths(x, y, centre)
    for i, color in zip(picks, colors, strict=True):
        for (_name, (s, (rows, cols))), ls in zip(paths.items(), ("-", "--"), strict=True):
            ax_h.plot(s, us[i][rows, cols] + vs[i][rows, cols], color=color, ls=ls, lw=1.2)
            ax_v.plot(s, vs[i][rows, cols], color=color, ls=ls, lw=1.0)
    ax_h.set_title(f"sections through ({centre[0]:.4g}, {centre[1]:.4g})\n"
                   "(dotted on the last map; colours: the maps' times)")
    ax_h.set_ylabel(axis_label("u", ds, "height u+v"))
    ax_v.set_ylabel(axis_label("v", ds))
    ax_v.set_xlabel(axis_label("x", ds, "distance from the centre"))
    ax_h.tick_params(labelbottom=False)
    ax_h.sharex(ax_v)
    ax_h.set_ylim(bottom=0.0)
    ax_v.set_ylim(bottom=0.0)
    ax_h.legend(handles=[Line2D([], [], color="0.3", ls="-", label="along x"),
                         Line2D([], [], color="0.3", ls="--", label="along the diagonal")],
                loc="upper right")


def section_heights(u: np.ndarray, x: np.ndarray, y: np.ndarray, centre: tuple[float, float]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``u`` at the same distances from ``centre`` along the axes and along the diagonals.

    Returns ``(r, along_axes, along_diagonals)``: for each whole number ``m`` of diagonal cells,
    ``r = m*sqrt(2)*dx`` and the mean of ``u`` at the four diagonal nodes ``(±m, ±m)``, against
    the mean of ``u`` at the four axis points at distance ``r`` (linear interpolation between
    nodes along the axes).
    """
    dx = float(x[1] - x[0])
    i0 = int(np.argmin(np.abs(x - centre[0])))
    k0 = int(np.argmin(np.abs(y - centre[1])))
    reach = min(i0, k0, x.size - 1 - i0, y.size - 1 - k0)
    radii, axes_h, diag_h = [], [], []
    for m in range(0, int(reach / np.sqrt(2)) + 1):
        r = m * np.sqrt(2.0)
        a, frac = int(np.floor(r)), r - np.floor(r)
        if a + 1 > reach:
            break

        def along(di: int, dk: int, a: int = a, frac: float = frac) -> float:
            near = u[k0 + dk * a, i0 + di * a]
            far = u[k0 + dk * (a + 1), i0 + di * (a + 1)]
            return float((1 - frac) * near + frac * far)

        axes_h.append(np.mean([along(1, 0), along(-1, 0), along(0, 1), along(0, -1)]))
        diag_h.append(np.mean([u[k0 + m, i0 + m], u[k0 - m, i0 - m], u[k0 + m, i0 - m],
                               u[k0 - m, i0 + m]]))
        radii.append(r * dx)
    return np.asarray(radii), np.asarray(axes_h), np.asarray(diag_h)


@styled
def plot_sections(ds: Any, path: str | Path, centre: tuple[float, float] | None = None,
                  title: str = "", frames: int = 4) -> Path:
    """``u`` against the distance from ``centre`` along the axes (solid) and diagonals (dashed).

    The default centre is the node where the last frame's ``u`` is largest.
    """
    plt = agg()
    ds = local(ds)
    x, y = ds["x"].values, ds["y"].values
    us = ds["u"].values
    t = ds["time"].values
    if centre is None:
        top = np.unravel_index(int(np.argmax(us[-1])), us[-1].shape)
        centre = (float(x[top[1]]), float(y[top[0]]))
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    cmap = plt.get_cmap("viridis")
    start = first_busy([us])
    groups = distinct_frames([us], [start + j for j in pick_frames(t[start:], frames)])
    for j, group in enumerate(groups):
        i = group[0]
        r, along_axes, along_diag = section_heights(us[i], x, y, centre)
        color = cmap(0.9 * j / max(1, len(groups) - 1))
        when = group_title(t, group)
        ax.plot(r, along_axes, color=color, lw=1.4, label=f"axes, {when}")
        ax.plot(r, along_diag, color=color, lw=1.4, ls="--", label=f"diagonals, {when}")
    ax.set_xlabel(axis_label("x", ds, f"distance from ({centre[0]:.3g}, {centre[1]:.3g})"))
    ax.set_ylabel(axis_label("u", ds))
    ax.legend(ncol=2)
    ax.set_title(heading(ds, title, width=None))
    return save_figure(fig, path)


def animate_maps(ds: Any, path: str | Path, title: str = "", fps: float | None = None,
                 size: tuple[int, int] | None = None) -> Path:
    """Animate every saved frame of a 2-D run (:func:`grainflow.viz.animation.animate_maps` at
    ``fps`` frames a second and ``size`` pixels; default at least 3 s long)."""
    from grainflow.playback import Playback
    from grainflow.viz.animation import animate_maps as animate

    return animate(local(ds), path, title, Playback(fps, size))
