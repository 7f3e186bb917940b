"""Figures of 2-D results: shaded height maps of the layers, sections, and animations.

* :func:`plot_maps` -- the standing layer ``u`` as a shaded relief and the rolling layer ``v``
  as a height map, one column per chosen time, with a common colour scale per row.
* :func:`plot_sections` -- ``u`` along the x-axis and along the diagonal through a point, the
  measure of how far the four-direction pile is from round (docs/2d.md).
* :func:`animate_maps` -- every saved frame as a GIF (Pillow) or MP4 (ffmpeg), drawn by
  :mod:`grainflow.viz.animation`.

Written with the non-interactive Agg backend, atomically, through
:func:`grainflow.viz.common.save_figure`; axis labels come from :mod:`grainflow.fields`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.fields import label
from grainflow.viz.common import (
    agg,
    heading,
    pick_frames,
    save_figure,
)

__all__ = ["animate_maps", "is_2d", "plot_maps", "plot_sections", "section_heights"]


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


def _extent(ds: Any) -> tuple[float, float, float, float]:
    x, y = ds["x"].values, ds["y"].values
    h = 0.5 * float(x[1] - x[0])
    return (float(x[0]) - h, float(x[-1]) + h, float(y[0]) - h, float(y[-1]) + h)


def _relief(u: np.ndarray, vmax: float, dx: float) -> np.ndarray:
    """RGB of ``u`` coloured by height and shaded by a light from the north-west."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LightSource, Normalize

    light = LightSource(azdeg=315, altdeg=45)
    # LightSource takes row 0 as the top (north); the maps are drawn with row 0 at the bottom
    rgb: np.ndarray = light.shade(u[::-1], cmap=plt.get_cmap("copper"), norm=Normalize(0, vmax),
                                  blend_mode="soft", vert_exag=1.0, dx=dx, dy=dx)[::-1]
    return rgb


def plot_maps(ds: Any, path: str | Path, times: Sequence[float] | None = None,
              title: str = "", frames: int = 4) -> Path:
    """Shaded relief of ``u`` (top row) and height map of ``v`` (bottom row) at a few times.

    Parameters
    ----------
    ds
        A 2-D result of :func:`grainflow.simulate`.
    path
        Figure file to write (``.png``, ``.pdf``, ``.svg``).
    times
        Times to show (the nearest saved frames); default ``frames`` times spread over the run.
    title
        Figure title; the model and its parameters are appended.
    frames
        How many frames to show when ``times`` is not given.
    """
    plt = agg()
    t = ds["time"].values
    picks = _frames(t, times, frames)
    cols = max(1, len(picks))
    fig, axes = plt.subplots(2, cols, figsize=(3.3 * cols + 0.8, 6.4), squeeze=False,
                             sharex=True, sharey=True)
    us, vs = ds["u"].values, ds["v"].values
    umax = float(us.max()) if us.size and us.max() > 0 else 1.0
    vtop = float(vs.max()) if vs.size and vs.max() > 0 else 1.0
    extent = _extent(ds)
    dx = float(ds["x"].values[1] - ds["x"].values[0])
    image = None
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    for c, i in enumerate(picks):
        ax, ax2 = axes[0, c], axes[1, c]
        ax.imshow(_relief(us[i], umax, dx), origin="lower", extent=extent)
        ax.set_title(f"t = {float(t[i]):.3g}, max u = {float(us[i].max()):.3g}", fontsize=9)
        image = ax2.imshow(vs[i], origin="lower", extent=extent, cmap="Reds", vmin=0.0,
                           vmax=vtop, interpolation="nearest")
        ax2.set_title(f"max v = {float(vs[i].max()):.3g}", fontsize=9)
        ax2.set_xlabel(label("x"))
        if c == 0:
            ax.set_ylabel(label("y"))
            ax2.set_ylabel(label("y"))
    fig.colorbar(ScalarMappable(Normalize(0, umax), cmap="copper"), ax=axes[0, :].tolist(),
                 label=label("u"), shrink=0.9)
    if image is not None:
        fig.colorbar(image, ax=axes[1, :].tolist(), label=label("v"), shrink=0.9)
    fig.suptitle(heading(ds, title, width=None), fontsize=10)
    return save_figure(fig, path)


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


def plot_sections(ds: Any, path: str | Path, centre: tuple[float, float] | None = None,
                  title: str = "", frames: int = 4) -> Path:
    """``u`` against the distance from ``centre`` along the axes (solid) and diagonals (dashed).

    The default centre is the node where the last frame's ``u`` is largest.
    """
    plt = agg()
    x, y = ds["x"].values, ds["y"].values
    us = ds["u"].values
    t = ds["time"].values
    if centre is None:
        top = np.unravel_index(int(np.argmax(us[-1])), us[-1].shape)
        centre = (float(x[top[1]]), float(y[top[0]]))
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    cmap = plt.get_cmap("viridis")
    picks = _frames(t, None, frames)
    for j, i in enumerate(picks):
        r, along_axes, along_diag = section_heights(us[i], x, y, centre)
        color = cmap(j / max(1, len(picks) - 1))
        ax.plot(r, along_axes, color=color, lw=1.4, label=f"axes, t={float(t[i]):.3g}")
        ax.plot(r, along_diag, color=color, lw=1.4, ls="--",
                label=f"diagonals, t={float(t[i]):.3g}")
    ax.set_xlabel(f"distance from ({centre[0]:.3g}, {centre[1]:.3g}) [L]")
    ax.set_ylabel(label("u"))
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(heading(ds, title, width=None), fontsize=10)
    return save_figure(fig, path)


def animate_maps(ds: Any, path: str | Path, title: str = "", fps: float | None = None,
                 size: tuple[int, int] | None = None) -> Path:
    """Animate every saved frame of a 2-D run (:func:`grainflow.viz.animation.animate_maps` at
    ``fps`` frames a second and ``size`` pixels; default at least 3 s long)."""
    from grainflow.playback import Playback
    from grainflow.viz.animation import animate_maps as animate

    return animate(ds, path, title, Playback(fps, size))
