"""What a report says about its results, as HTML fragments: the scenario, the summary, the mass
ledger and the figures (drawn by :mod:`grainflow.viz`, embedded as PNG).

Every text taken from a result is escaped; the figures are ``data:`` URIs, so the page needs
no file beside it.
"""

from __future__ import annotations

import base64
import tempfile
from collections.abc import Callable, Sequence
from functools import partial
from html import escape
from pathlib import Path
from typing import Any

from grainflow.diagnostics import property_report, summary, summary_lines

__all__ = [
    "LEDGER_ROWS", "figure_blocks", "ledger_table", "overview", "scenario_block",
    "summary_table",
]

#: Most rows of a ledger table (saved frames spread over the run, the first and last kept).
LEDGER_ROWS = 25


def _table(head: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    attr = f' class="{cls}"' if cls else ""
    out = [f"<table{attr}><thead><tr>"]
    out += [f"<th>{escape(h)}</th>" for h in head]
    out.append("</tr></thead><tbody>")
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _g(value: float, digits: int = 6) -> str:
    return f"{value:.{digits}g}"


def summary_table(results: Sequence[Any], names: Sequence[str]) -> str:
    """One column per result: how the run ended, its steps, the mass change and the ledger,
    the overshoot of ``max(u+v)`` and the slope, Properties 5.1-5.4; then each result's
    summary as ``grainflow run`` prints it."""
    words = {True: "ok", False: "VIOLATED", None: "n/a (a source pours)"}
    columns = []
    for ds in results:
        s, props = summary(ds), property_report(ds)
        columns.append([
            str(s["model"]), f"{s['status']} at t = {_g(s['t'])}",
            f"{s['steps']} ({s['rejected_steps']} rejected)", f"{s['wall_seconds']:.2f}",
            _g(float(ds["mass"].values[0])), f"{s['mass_change']:+.6g}", _g(s["inflow"]),
            _g(s["outflow"]), f"{s['ledger_final']:+.3g}", f"{s['ledger_error']:.3g}",
            _g(s["overshoot"]), f"{_g(s['max_slope'])} (alpha = {float(ds.attrs['alpha']):g})",
            *(words[props[k]] for k in ("5.1", "5.2", "5.3", "5.4")),
        ])
    labels = ["model", "end", "steps", "wall time [s]", "mass at t = 0", "mass change",
              "inflow", "outflow", "ledger at the end", "largest |ledger|",
              "rise of max(u+v)", "largest slope", "Property 5.1 (max(u+v) never rises)",
              "Property 5.2 (slope at most alpha)", "Property 5.3 (u, v >= 0)",
              "Property 5.4 (u never falls)"]
    rows = [[label, *(c[k] for c in columns)] for k, label in enumerate(labels)]
    lines = "\n".join(line for ds in results for line in summary_lines(ds))
    return (_table(["", *names], rows, "summary")
            + f"<pre class=\"lines\">{escape(lines)}</pre>")


def ledger_table(ds: Any) -> str:
    """The mass ledger at up to :data:`LEDGER_ROWS` saved frames: ``mass``, ``inflow``,
    ``outflow`` and ``mass - mass(0) - inflow + outflow``, which a conservative scheme keeps
    at round-off."""
    from grainflow.viz.common import pick_frames

    t = ds["time"].values
    picks = pick_frames(t, LEDGER_ROWS)
    cols = [ds[name].values for name in ("mass", "inflow", "outflow", "ledger_error")]
    rows = [[_g(float(t[i])), *(_g(float(c[i]), 10) if k < 3 else f"{float(c[i]):+.3e}"
                                for k, c in enumerate(cols))] for i in picks]
    note = (f"<p class=\"note\">{len(picks)} of {t.size} saved frames.</p>"
            if len(picks) < t.size else "")
    return _table(["t", "mass", "inflow", "outflow", "mass - mass(0) - inflow + outflow"],
                  rows, "ledger") + note


def scenario_block(ds: Any, name: str) -> str:
    """The scenario the result was run from (its ``scenario`` attribute, TOML), with its
    title and description; a note when the result does not carry it."""
    text = str(ds.attrs.get("scenario", "")).strip()
    if not text:
        return f"<p class=\"note\">{escape(name)}: the result does not carry its scenario.</p>"
    import tomllib

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        data = {}
    head = ""
    if isinstance(data.get("title"), str):
        head += f"<p><b>{escape(data['title'])}</b></p>"
    if isinstance(data.get("description"), str):
        head += f"<p>{escape(data['description'])}</p>"
    return head + f"<pre class=\"toml\">{escape(text)}</pre>"


def _png(draw: Callable[[Path], Any]) -> str:
    """The figure ``draw(path)`` writes, as a ``data:`` URI."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "figure.png"
        draw(path)
        data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f"data:image/png;base64,{data}"


def _figure(caption: str, draw: Callable[[Path], Any]) -> str:
    return (f"<figure><img alt=\"{escape(caption)}\" src=\"{_png(draw)}\">"
            f"<figcaption>{escape(caption)}</figcaption></figure>")


def figure_blocks(results: Sequence[Any], names: Sequence[str], title: str) -> list[str]:
    """The figures of the results, drawn by the functions of :mod:`grainflow.viz`: profiles,
    the paper's layout and the growth of ``u`` in 1-D (the comparison figure for several);
    the maps and the sections of each 2-D result."""
    from grainflow.viz.maps import is_2d, plot_maps, plot_sections
    from grainflow.viz.profiles import plot_growth, plot_paper_figure, plot_profiles

    blocks: list[str] = []
    flat = [(ds, n) for ds, n in zip(results, names, strict=True) if not is_2d(ds)]
    if flat:
        sets, labels = [ds for ds, _ in flat], [n for _, n in flat]
        if len(flat) > 1:
            from grainflow.viz.compare import plot_comparison

            blocks.append(_figure("The results compared: profiles and max(u+v) against time",
                                  lambda p: plot_comparison(dict(zip(labels, sets,
                                                                     strict=True)), p,
                                                            title=title)))
        blocks.append(_figure("Profiles of u and u+v at a few times; max(u+v) and mass",
                              lambda p: plot_profiles(sets, p, title=title)))
        blocks.append(_figure("Growth of the standing layer, u(t) - u(0)",
                              lambda p: plot_growth(sets, p, title=title)))
        for ds, n in flat:
            blocks.append(_figure(f"{n}: the layers at the paper's times",
                                  partial(plot_paper_figure, ds, title=title)))
    for ds, n in zip(results, names, strict=True):
        if is_2d(ds):
            blocks.append(_figure(f"{n}: maps of u and v",
                                  partial(plot_maps, ds, title=title)))
            blocks.append(_figure(f"{n}: u along the axes and the diagonals",
                                  partial(plot_sections, ds, title=title)))
    return blocks


def overview(ds: Any) -> dict[str, str]:
    """The lines of a result's header: model and parameters, table, saved times."""
    a = ds.attrs
    params = ", ".join(f"{k} = {float(a[k]):g}" for k in ("alpha", "beta", "gamma") if k in a)
    shape = " x ".join(str(ds.sizes[d]) for d in ("x", "y") if d in ds.sizes)
    t = ds["time"].values
    return {"model": f"{a.get('model', '')} ({params})", "nodes": shape,
            "frames": f"{t.size} saved frames, t = {_g(float(t[0]))} to {_g(float(t[-1]))}",
            "version": str(a.get("grainflow_version", ""))}
