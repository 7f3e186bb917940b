"""The interactive views of a report, made with plotly: a time slider over the profiles
(1-D, several results on shared axes) or over the map of ``u`` with a cross-section (2-D),
hover read-outs of ``u``, ``v`` and ``u + v``.

Each view is a ``<div>`` of plotly's figure (:func:`figure_div`); the page inlines plotly.js
once (:func:`plotly_js`), so the report opens with no server and no network. A view holds at
most :data:`MAX_FRAMES` frames (spread evenly over the run, first and last kept) and, in 2-D,
at most :data:`MAX_NODES` nodes a side (every k-th node): the page says when it shows fewer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grainflow.fields import unit
from grainflow.viz.common import local, pick_frames

__all__ = [
    "MAX_FRAMES", "MAX_NODES", "View", "figure_div", "map_view", "missing_plotly", "plotly_js",
    "profile_view",
]

#: Most frames of one interactive view, and most nodes a side of a 2-D one.
MAX_FRAMES = 120
MAX_NODES = 121

_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")
_SAND = "rgba(200, 164, 110, 0.55)"


@dataclass(frozen=True)
class View:
    """A plotly figure and what it leaves out (empty: every frame and node)."""

    figure: Any
    note: str = ""


def missing_plotly() -> str | None:
    """The line to print when plotly is not installed (``None`` when it is)."""
    try:
        import plotly  # noqa: F401
    except ImportError:
        return ("the report's interactive views need plotly, which is not installed: "
                "pip install 'grainflow[report]'")
    return None


def plotly_js() -> str:
    """plotly.js itself, to inline once in a page."""
    from plotly.offline import get_plotlyjs

    return str(get_plotlyjs())


def figure_div(view: View, div_id: str) -> str:
    """The ``<div>`` of a view (plotly.js not included: :func:`plotly_js`)."""
    return str(view.figure.to_html(full_html=False, include_plotlyjs=False, div_id=div_id,
                                   auto_play=False,
                                   config={"displaylogo": False, "responsive": True}))


def _times(results: Sequence[Any]) -> np.ndarray:
    """The slider's times: every saved time of every result, at most :data:`MAX_FRAMES`."""
    times = np.unique(np.concatenate([ds["time"].values for ds in results]))
    return times[pick_frames(times, MAX_FRAMES)]


def _nearest(ds: Any, t: float) -> int:
    return int(np.argmin(np.abs(ds["time"].values - t)))


def _slider(names: list[str], label: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """plotly's slider over the frames ``names`` (at the last one: the page opens on the end of
    the run) and its play/pause buttons."""
    now = {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
           "transition": {"duration": 0}}
    steps = [{"method": "animate", "label": n, "args": [[n], now]} for n in names]
    slider = {"active": len(names) - 1, "steps": steps, "x": 0.08, "len": 0.92, "y": -0.06,
              "currentvalue": {"prefix": label, "font": {"size": 13}}, "pad": {"t": 30}}
    play = {"frame": {"duration": 250, "redraw": True}, "fromcurrent": True,
            "transition": {"duration": 0}, "mode": "immediate"}
    buttons = [{"type": "buttons", "direction": "left", "x": 0.0, "y": -0.06,
                "xanchor": "left", "yanchor": "top", "pad": {"t": 38},
                "buttons": [{"label": "▶", "method": "animate", "args": [None, play]},
                            {"label": "❚❚", "method": "animate",
                             "args": [[None], {**now, "mode": "immediate"}]}]}]
    return [slider], buttons


def _profile_traces(results: Sequence[Any], names: Sequence[str], t: float) -> list[Any]:
    """The traces of the 1-D view at time ``t``: per result ``u`` (filled when alone),
    ``u + v`` (hover: ``u``, ``v``, ``u + v``) and ``v`` at its own scale below."""
    import plotly.graph_objects as go

    traces: list[Any] = []
    alone = len(results) == 1
    for k, (ds, name) in enumerate(zip(results, names, strict=True)):
        i = _nearest(ds, t)
        x = ds["x"].values
        u, v = ds["u"].values[i], ds["v"].values[i]
        colour = _COLOURS[k % len(_COLOURS)]
        shown = float(ds["time"].values[i])
        tag = name if abs(shown - t) <= 1e-9 * max(1.0, abs(t)) else f"{name} (t = {shown:.4g})"
        both = np.stack([u, v], axis=1)
        traces += [
            go.Scatter(x=x, y=u, name=f"u, {tag}", legendgroup=name, mode="lines",
                       line={"color": colour, "width": 1, "dash": "dot"},
                       fill="tozeroy" if alone else None, fillcolor=_SAND, hoverinfo="skip"),
            go.Scatter(x=x, y=u + v, name=f"u+v, {tag}", legendgroup=name, mode="lines",
                       line={"color": colour, "width": 2}, customdata=both,
                       hovertemplate=f"{name}<br>x = %{{x:.4g}}<br>u = %{{customdata[0]:.5g}}"
                                     "<br>v = %{customdata[1]:.5g}<br>u+v = %{y:.5g}"
                                     "<extra></extra>"),
            go.Scatter(x=x, y=v, name=f"v, {tag}", legendgroup=name, mode="lines",
                       line={"color": colour, "width": 1.5}, xaxis="x2", yaxis="y2",
                       showlegend=False, customdata=np.stack([u, u + v], axis=1),
                       hovertemplate=f"{name}<br>x = %{{x:.4g}}<br>u = %{{customdata[0]:.5g}}"
                                     "<br>v = %{y:.5g}<br>u+v = %{customdata[1]:.5g}"
                                     "<extra></extra>"),
        ]
    return traces


def _in(name: str, ds: Any) -> str:
    """`` [m]``, `` [L]``: the unit of ``name`` in ``ds`` (:func:`grainflow.fields.unit`),
    ``""`` for a pure number."""
    text = unit(name, ds)
    return f" [{text}]" if text else ""


def _coordinate(name: str, ds: Any) -> str:
    """``"x [m]"``, or ``"x - 500000 [m]"`` for coordinates counted from a far-off origin
    (:func:`grainflow.viz.common.local`)."""
    origin = ds[name].attrs.get("origin")
    shift = "" if origin is None else f" - {float(origin):.10g}"
    return f"{name}{shift}{_in(name, ds)}"


def profile_view(results: Sequence[Any], names: Sequence[str]) -> View:
    """The 1-D view: ``u`` and ``u + v`` over the table (top), ``v`` at its own scale (below),
    a time slider over the saved frames of every result."""
    import plotly.graph_objects as go

    times = _times(results)
    labels = [f"{t:.6g}" for t in times]
    frames = [go.Frame(name=n, data=_profile_traces(results, names, float(t)))
              for n, t in zip(labels, times, strict=True)]
    top = max(float(np.max(ds["u"].values + ds["v"].values)) for ds in results) or 1.0
    vtop = max(float(np.max(ds["v"].values)) for ds in results) or 1.0
    fig = go.Figure(data=frames[-1].data, frames=frames)
    sliders, buttons = _slider(labels, "t = ")
    first = results[0] if results else None
    fig.update_layout(
        height=620, margin={"l": 70, "r": 20, "t": 30, "b": 110}, hovermode="closest",
        xaxis={"domain": [0, 1], "anchor": "y", "showticklabels": False},
        yaxis={"domain": [0.36, 1], "title": "height u, u+v" + _in("u", first),
               "range": [0, 1.08 * top]},
        xaxis2={"domain": [0, 1], "anchor": "y2", "matches": "x",
                "title": "x" + _in("x", first)},
        yaxis2={"domain": [0, 0.28], "title": "rolling layer v" + _in("v", first),
                "range": [0, 1.08 * vtop]},
        legend={"orientation": "h", "y": 1.02, "yanchor": "bottom", "x": 0},
        sliders=sliders, updatemenus=buttons, template="plotly_white")
    total = len(np.unique(np.concatenate([ds["time"].values for ds in results])))
    note = f"{len(times)} of {total} saved times" if len(times) < total else ""
    return View(fig, note)


def section_row(ds: Any) -> int:
    """The row of the 2-D view's cross-section: through the top of ``u`` at the last frame."""
    u = ds["u"].values[-1]
    return int(np.unravel_index(int(np.argmax(u)), u.shape)[0])


def _map_traces(ds: Any, i: int, every: int, row: int) -> list[Any]:
    """The heatmap of ``u`` at frame ``i`` (hover: ``u``, ``v``, ``u + v``) and the section of
    ``u`` and ``u + v`` along row ``row``."""
    import plotly.graph_objects as go

    x, y = ds["x"].values, ds["y"].values
    u, v = ds["u"].values[i], ds["v"].values[i]
    sub = (slice(None, None, every), slice(None, None, every))
    # float32 typed arrays: 7 digits, more than the read-outs show, at half the size
    cells = np.stack([v[sub], (u + v)[sub]], axis=2).astype(np.float32)
    return [
        go.Heatmap(x=x[::every], y=y[::every], z=u[sub].astype(np.float32), customdata=cells,
                   colorscale="Viridis", colorbar={"title": {"text": "u" + _in("u", ds)}, "x": 0.47,
                                                   "xanchor": "left", "len": 0.9},
                   hovertemplate="x = %{x:.4g}, y = %{y:.4g}<br>u = %{z:.5g}"
                                 "<br>v = %{customdata[0]:.5g}<br>u+v = %{customdata[1]:.5g}"
                                 "<extra></extra>"),
        go.Scatter(x=x, y=u[row], name="u", mode="lines", fill="tozeroy", fillcolor=_SAND,
                   line={"color": "#7a5c2e", "width": 1}, xaxis="x2", yaxis="y2",
                   customdata=np.stack([v[row], u[row] + v[row]], axis=1),
                   hovertemplate="x = %{x:.4g}<br>u = %{y:.5g}<br>v = %{customdata[0]:.5g}"
                                 "<br>u+v = %{customdata[1]:.5g}<extra></extra>"),
        go.Scatter(x=x, y=u[row] + v[row], name="u+v", mode="lines", xaxis="x2", yaxis="y2",
                   line={"color": "#d62728", "width": 1.5}, hoverinfo="skip"),
    ]


def map_view(ds: Any) -> View:
    """The 2-D view: the map of ``u`` (one colour scale for the run) beside its section along
    the row through the final top, a time slider over the saved frames."""
    import plotly.graph_objects as go

    ds = local(ds)
    times = ds["time"].values
    picks = pick_frames(times, MAX_FRAMES)
    nodes = max(ds.sizes["x"], ds.sizes["y"])
    every = -(-nodes // MAX_NODES)
    row = section_row(ds)
    labels = [f"{float(times[i]):.6g}" for i in picks]
    frames = [go.Frame(name=n, data=_map_traces(ds, i, every, row))
              for n, i in zip(labels, picks, strict=True)]
    us, vs = ds["u"].values, ds["v"].values
    umax = float(us.max()) or 1.0
    htop = float((us + vs).max()) or 1.0
    fig = go.Figure(data=frames[-1].data, frames=frames)
    for frame in frames:
        frame.data[0].update(zmin=0.0, zmax=umax)
    fig.data[0].update(zmin=0.0, zmax=umax)
    y_row = float(ds["y"].values[row])
    x = ds["x"].values
    sliders, buttons = _slider(labels, "t = ")
    fig.update_layout(
        height=560, margin={"l": 60, "r": 20, "t": 40, "b": 110}, template="plotly_white",
        xaxis={"domain": [0, 0.46], "title": _coordinate("x", ds), "constrain": "domain"},
        yaxis={"scaleanchor": "x", "title": _coordinate("y", ds), "constrain": "domain"},
        xaxis2={"domain": [0.62, 1], "anchor": "y2", "title": _coordinate("x", ds)},
        yaxis2={"domain": [0, 1], "anchor": "x2", "range": [0, 1.08 * htop],
                "title": f"height along y = {y_row:.4g}" + _in("u", ds)},
        shapes=[{"type": "line", "x0": float(x[0]), "x1": float(x[-1]), "y0": y_row,
                 "y1": y_row, "xref": "x", "yref": "y",
                 "line": {"color": "white", "width": 1, "dash": "dash"}}],
        legend={"x": 1, "xanchor": "right", "y": 1}, sliders=sliders, updatemenus=buttons)
    notes = []
    if len(picks) < times.size:
        notes.append(f"{len(picks)} of {times.size} saved times")
    if every > 1:
        notes.append(f"the map shows every {every}th node")
    return View(fig, "; ".join(notes))
