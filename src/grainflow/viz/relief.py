"""The drawing of one 2-D map into a given matplotlib ``Axes``: the standing layer as
elevation with a hillshade and contours, the rolling layer on a log scale, the table's edge,
the walls and the source's footprint as lines of their own, and the sections through a point.

Each ``draw_*`` function draws into the ``Axes`` it is given and returns what a colour bar or a
legend needs, so that a figure, an animation or a report page can put maps together as it
likes; :func:`grainflow.viz.maps.plot_maps` is one such figure.

The colours are perceptually uniform (viridis for ``u``, magma for ``v``); the hillshade is a
separate layer of shadows and highlights laid over them (flat ground is left uncovered, so
equal heights keep equal colours there); off the table nothing is drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ELEVATION_CMAP", "ROLLING_CMAP", "Outlines", "contour_step", "draw_elevation",
    "draw_outlines", "draw_rolling", "draw_section_lines", "elevation_norm", "extent",
    "hillshade", "outline_handles", "rolling_norm", "section_paths",
]

ELEVATION_CMAP = "viridis"
ROLLING_CMAP = "magma_r"
#: How many decades below the largest ``v`` the log scale of the rolling layer reaches.
ROLLING_DECADES = 3
#: The grey of the bare table (``u = 0``) on the maps of ``u``.
EMPTY_GREY = 0.9
_EDGE = "black"
_WALL_FILL = "0.62"
_WALL_LINE = "0.15"
_SOURCE = "#E8175D"


@dataclass(frozen=True)
class Outlines:
    """What a map draws as lines besides the layers, as masks on the ``(y, x)`` nodes.

    Attributes
    ----------
    table
        True on the table (active and wall nodes); its boundary is the table's edge.
    walls
        True on wall nodes.
    source
        True where the source pours at some time of the run (its footprint).
    """

    table: np.ndarray | None = None
    walls: np.ndarray | None = None
    source: np.ndarray | None = None

    @classmethod
    def rectangle(cls, shape: tuple[int, int]) -> Outlines:
        """The outlines known without the scenario: the rectangle inside the edge nodes."""
        table = np.ones(shape, dtype=bool)
        table[0, :] = table[-1, :] = table[:, 0] = table[:, -1] = False
        return cls(table=table)


def extent(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    """The image extent of nodes ``x``, ``y`` drawn as cells centred on them."""
    hx = 0.5 * float(x[1] - x[0]) if x.size > 1 else 0.5
    hy = 0.5 * float(y[1] - y[0]) if y.size > 1 else hx
    return (float(x[0]) - hx, float(x[-1]) + hx, float(y[0]) - hy, float(y[-1]) + hy)


def contour_step(top: float, lines: int = 8) -> float:
    """A round height step (1, 2, 2.5 or 5 times a power of ten) giving about ``lines``
    contours up to ``top``."""
    if not np.isfinite(top) or top <= 0:
        return 1.0
    raw = top / lines
    power = 10.0 ** np.floor(np.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * power >= raw:
            return float(m * power)
    return float(10 * power)


def elevation_norm(top: float) -> Any:
    """The colour scale of ``u``: linear from 0 to ``top`` (to 1 for an empty run)."""
    from matplotlib.colors import Normalize

    return Normalize(0.0, top if top > 0 else 1.0)


def rolling_norm(top: float) -> Any:
    """The colour scale of ``v``: logarithmic over :data:`ROLLING_DECADES` decades below
    ``top``, so a thin rolling layer stays visible beside a thick one."""
    from matplotlib.colors import LogNorm

    top = top if top > 0 else 1.0
    return LogNorm(top * 10.0**-ROLLING_DECADES, top)


def hillshade(u: np.ndarray, dx: float, dy: float, azimuth: float = 315.0,
              altitude: float = 45.0, strength: float = 0.4) -> np.ndarray:
    """RGBA of a shading layer: black where a face turns away from the light, white where it
    turns towards it, transparent on flat ground.

    ``u[k, i]`` has row ``k = 0`` at the smallest ``y`` (south); the light comes from
    ``azimuth`` degrees clockwise from north (315: the north-west) at ``altitude`` degrees.

    Notes
    -----
    The intensity is ``n . l`` with the unit normal ``n = (-u_x, -u_y, 1)/|.|`` and the unit
    vector ``l`` towards the light; flat ground has ``sin(altitude)``. The shadow's opacity is
    ``strength`` times how far the intensity falls below that, the highlight's how far it rises
    towards 1, so no colour is changed where the pile is flat.
    """
    gy, gx = np.gradient(u, dy, dx) if min(u.shape) > 1 else (np.zeros_like(u),) * 2
    az, alt = np.radians(azimuth), np.radians(altitude)
    light = np.array([np.sin(az) * np.cos(alt), np.cos(az) * np.cos(alt), np.sin(alt)])
    intensity = (-gx * light[0] - gy * light[1] + light[2]) / np.sqrt(1.0 + gx**2 + gy**2)
    flat = light[2]
    dark = np.clip((flat - intensity) / flat, 0.0, 1.0)
    bright = np.clip((intensity - flat) / (1.0 - flat), 0.0, 1.0)
    rgba = np.zeros((*u.shape, 4))
    rgba[..., :3] = (bright > 0)[..., None] * 1.0
    rgba[..., 3] = strength * np.maximum(dark, bright)
    return rgba


def _masked(a: np.ndarray, outlines: Outlines) -> np.ndarray:
    off = np.zeros(a.shape, dtype=bool)
    if outlines.table is not None:
        off |= ~outlines.table
    if outlines.walls is not None:
        off |= outlines.walls
    return np.ma.masked_where(off, a)


def draw_elevation(ax: Any, x: np.ndarray, y: np.ndarray, u: np.ndarray, *, norm: Any,
                   outlines: Outlines | None = None, step: float | None = None,
                   shade: bool = True) -> tuple[Any, Any]:
    """Draw the standing layer ``u`` (``(y, x)``) as elevation into ``ax``.

    Colours by height (:data:`ELEVATION_CMAP`, scale ``norm``; the bare table, ``u = 0``, in
    the light grey :data:`EMPTY_GREY`, off the table nothing), the :func:`hillshade` above
    them, contour lines every ``step`` (default :func:`contour_step` of ``norm.vmax``) and the
    :func:`draw_outlines`. Returns ``(image, contours)``: the colour bar's mappable and the
    contour set (``None`` without contours), for ``colorbar.add_lines``.
    """
    outlines = outlines or Outlines.rectangle(u.shape)
    box = extent(x, y)
    on = ~np.ma.getmaskarray(_masked(u, outlines))
    ax.imshow(np.ma.masked_where(~on, np.ones(u.shape)), origin="lower", extent=box,
              cmap="gray", vmin=0.0, vmax=1.0 / EMPTY_GREY, interpolation="nearest")
    image = ax.imshow(np.ma.masked_where(~on | (u <= 0), u), origin="lower", extent=box,
                      cmap=ELEVATION_CMAP, norm=norm, interpolation="nearest")
    if shade and min(u.shape) > 2:
        dx = float(x[1] - x[0])
        dy = float(y[1] - y[0])
        shading = hillshade(np.where(on, u, 0.0), dx, dy)
        shading[~on | (u <= 0), 3] = 0.0  # nothing to shade on the bare table
        ax.imshow(shading, origin="lower", extent=box, interpolation="nearest")
    step = step or contour_step(float(norm.vmax))
    levels = np.arange(step, float(norm.vmax), step)
    contours = None
    if levels.size and float(u.max(initial=0.0)) > levels[0] and min(u.shape) > 1:
        contours = ax.contour(x, y, _masked(u, outlines), levels=levels, colors="white",
                              linewidths=0.45, alpha=0.8)
        contours.set_gid("contours")
    draw_outlines(ax, x, y, outlines)
    ax.grid(False)
    ax.set_aspect("equal")
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    return image, contours


def draw_rolling(ax: Any, x: np.ndarray, y: np.ndarray, v: np.ndarray, *, norm: Any,
                 outlines: Outlines | None = None) -> Any:
    """Draw the rolling layer ``v`` into ``ax`` on the scale ``norm`` (:func:`rolling_norm`);
    ``v`` below the scale's floor is left blank. Returns the image (the colour bar's
    mappable)."""
    outlines = outlines or Outlines.rectangle(v.shape)
    box = extent(x, y)
    shown = np.ma.masked_where(np.ma.getmaskarray(_masked(v, outlines)) | (v < norm.vmin), v)
    image = ax.imshow(shown, origin="lower", extent=box, cmap=ROLLING_CMAP, norm=norm,
                      interpolation="nearest")
    draw_outlines(ax, x, y, outlines)
    ax.grid(False)
    ax.set_aspect("equal")
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    return image


def draw_outlines(ax: Any, x: np.ndarray, y: np.ndarray, outlines: Outlines) -> list[Any]:
    """The table's edge (solid black, gid ``"table-edge"``), the walls (filled grey, outlined,
    gid ``"walls"``) and the source's footprint (dashed, gid ``"source"``) drawn into ``ax``
    as contour lines halfway between the nodes on either side."""
    drawn: list[Any] = []
    if min(x.size, y.size) < 2:
        return drawn
    box = extent(x, y)
    if outlines.walls is not None and outlines.walls.any():
        ax.imshow(np.ma.masked_where(~outlines.walls, np.ones(outlines.walls.shape)),
                  origin="lower", extent=box, cmap="gray", vmin=0.0, vmax=1.0 / float(_WALL_FILL),
                  interpolation="nearest")
        drawn.append(_outline(ax, x, y, outlines.walls, "walls", color=_WALL_LINE, lw=1.0))
    if outlines.table is not None and not outlines.table.all():
        drawn.append(_outline(ax, x, y, outlines.table, "table-edge", color=_EDGE, lw=1.1))
    if outlines.source is not None and _source_shown(outlines):
        drawn.append(_outline(ax, x, y, outlines.source, "source", color=_SOURCE, lw=1.0,
                              ls=(0, (3, 2))))
    return drawn


def outline_handles(outlines: Outlines) -> list[Any]:
    """Legend entries for what :func:`draw_outlines` draws of ``outlines``."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [Patch(facecolor=str(EMPTY_GREY), edgecolor="0.6",
                                label="bare table ($u$ = 0)")]
    if outlines.table is not None and not outlines.table.all():
        handles.append(Line2D([], [], color=_EDGE, lw=1.1, label="table's edge"))
    if outlines.walls is not None and outlines.walls.any():
        handles.append(Patch(facecolor=_WALL_FILL, edgecolor=_WALL_LINE, label="wall"))
    if _source_shown(outlines):
        handles.append(Line2D([], [], color=_SOURCE, lw=1.0, ls=(0, (3, 2)),
                              label="where the source pours (during the run)"))
    elif outlines.source is not None and outlines.source.any():
        handles.append(Patch(facecolor="none", edgecolor="none",
                             label="the source pours on the whole table"))
    return handles


def _source_shown(outlines: Outlines) -> bool:
    """Whether the source's footprint is drawn: it pours somewhere, not on the whole table
    (where its outline would be the table's edge again)."""
    source = outlines.source
    if source is None or not source.any():
        return False
    table = outlines.table if outlines.table is not None else np.ones(source.shape, bool)
    return not bool(source[table].all())


def _outline(ax: Any, x: np.ndarray, y: np.ndarray, mask: np.ndarray, gid: str, *,
             color: str, lw: float, ls: Any = "solid") -> Any:
    # pad by one node outside, so a mask that reaches the last node still closes
    dx, dy = float(x[1] - x[0]), float(y[1] - y[0])
    xp = np.concatenate(([x[0] - dx], x, [x[-1] + dx]))
    yp = np.concatenate(([y[0] - dy], y, [y[-1] + dy]))
    padded = np.zeros((mask.shape[0] + 2, mask.shape[1] + 2))
    padded[1:-1, 1:-1] = mask
    lines = ax.contour(xp, yp, padded, levels=[0.5], colors=[color], linewidths=lw,
                       linestyles=[ls])
    lines.set_gid(gid)
    return lines


def section_paths(x: np.ndarray, y: np.ndarray, centre: tuple[float, float]
                  ) -> dict[str, tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]]:
    """The nodes of the two sections through the node nearest ``centre``: along the x-axis
    and along the diagonal (x and y growing together), each as ``(s, (rows, cols))`` with the
    signed distance ``s`` from the centre."""
    i0 = int(np.argmin(np.abs(x - centre[0])))
    k0 = int(np.argmin(np.abs(y - centre[1])))
    dx = float(x[1] - x[0])
    cols = np.arange(x.size)
    along = (x - x[i0], (np.full(x.size, k0), cols))
    lo = -min(i0, k0)
    hi = min(x.size - 1 - i0, y.size - 1 - k0)
    m = np.arange(lo, hi + 1)
    diagonal = (m * np.hypot(dx, float(y[1] - y[0])), (k0 + m, i0 + m))
    return {"x-axis": along, "diagonal": diagonal}


def draw_section_lines(ax: Any, x: np.ndarray, y: np.ndarray, centre: tuple[float, float]
                       ) -> list[Any]:
    """The two sections of :func:`section_paths` drawn on a map as thin dotted lines."""
    drawn = []
    for _name, (_s, (rows, cols)) in section_paths(x, y, centre).items():
        (line,) = ax.plot(x[cols], y[rows], color="black", lw=0.9, ls=(0, (1, 1.5)))
        line.set_gid("section")
        drawn.append(line)
    return drawn
