"""A report of one run, or a comparison of several: one self-contained HTML page.

:func:`write_report` (the command line's ``grainflow report RESULT... --out report.html``)
writes a page that opens with no server and no network -- plotly.js, the style and every
figure are inside it:

- an interactive view (:mod:`~grainflow.report.interactive`): a time slider over the profiles
  (1-D, every result on the same axes) or over the map of ``u`` with a cross-section (2-D),
  hover read-outs of ``u``, ``v`` and ``u + v``;
- the summary (:func:`grainflow.diagnostics.summary`, Properties 5.1-5.4), one column per
  result;
- the mass ledger at the saved frames;
- the figures of :mod:`grainflow.viz`, embedded as PNG;
- the scenario each result was run from (its ``scenario`` attribute).

The interactive views need plotly (``pip install 'grainflow[report]'``).
"""

from __future__ import annotations

from collections.abc import Sequence
from html import escape
from pathlib import Path
from typing import Any

from grainflow.io import atomic_file
from grainflow.report.content import (
    figure_blocks,
    ledger_table,
    overview,
    scenario_block,
    summary_table,
)
from grainflow.report.interactive import (
    figure_div,
    map_view,
    missing_plotly,
    plotly_js,
    profile_view,
)
from grainflow.report.page import page

__all__ = ["missing_plotly", "write_report"]


def _title(results: Sequence[Any], names: Sequence[str]) -> str:
    if len(results) > 1:
        return "Comparison of " + ", ".join(names)
    import tomllib

    try:
        title = tomllib.loads(str(results[0].attrs.get("scenario", ""))).get("title")
    except tomllib.TOMLDecodeError:
        title = None
    return f"{names[0]}: {title}" if isinstance(title, str) else names[0]


def _views(results: Sequence[Any], names: Sequence[str]) -> str:
    """The interactive views: one for the 1-D results together, one per 2-D result."""
    from grainflow.viz.maps import is_2d

    parts: list[str] = []
    flat = [k for k, ds in enumerate(results) if not is_2d(ds)]
    if flat:
        view = profile_view([results[k] for k in flat], [names[k] for k in flat])
        parts.append("<p class=\"note\">The view opens on the last saved frame: move the "
                     "slider (or press ▶ from its start) to step through the saved frames; "
                     "hover a curve to read u, v and u+v. The lower panel draws v at its own "
                     "scale.</p>")
        if view.note:
            parts.append(f"<p class=\"note\">Shown: {escape(view.note)}.</p>")
        parts.append(f"<div class=\"view\">{figure_div(view, 'view-profiles')}</div>")
    for k, ds in enumerate(results):
        if not is_2d(ds):
            continue
        view = map_view(ds)
        parts.append(f"<h3>{escape(names[k])}</h3><p class=\"note\">The view opens on the last "
                     "saved frame: move the slider to step through the saved frames; hover the "
                     "map to read u, v and u+v. The right "
                     "panel is the section along the dashed line (the row through the top of "
                     "the pile at the end).</p>")
        if view.note:
            parts.append(f"<p class=\"note\">Shown: {escape(view.note)}.</p>")
        parts.append(f"<div class=\"view\">{figure_div(view, f'view-map-{k}')}</div>")
    return "".join(parts)


def _each(results: Sequence[Any], names: Sequence[str], block: Any) -> str:
    if len(results) == 1:
        return str(block(results[0], names[0]))
    return "".join(f"<h3>{escape(n)}</h3>{block(ds, n)}"
                   for ds, n in zip(results, names, strict=True))


def write_report(results: Sequence[Any], path: str | Path,
                 names: Sequence[str] | None = None, title: str | None = None) -> Path:
    """Write the report of ``results`` to ``path`` (one HTML file, written atomically).

    Parameters
    ----------
    results
        Results of :func:`grainflow.simulate` (1-D or 2-D; several make a comparison).
    path
        The ``.html`` file to write.
    names
        A name per result (default: its ``scenario_name`` attribute and model).
    title
        The page's title (default: the scenario's title, or "Comparison of ...").

    Raises
    ------
    ModuleNotFoundError
        Without plotly (``pip install 'grainflow[report]'``).
    """
    missing = missing_plotly()
    if missing is not None:
        raise ModuleNotFoundError(missing)
    if not results:
        raise ValueError("a report needs at least one result")
    names = list(names) if names is not None else [
        f"{ds.attrs.get('scenario_name', 'result')}-{ds.attrs.get('model', k)}"
        for k, ds in enumerate(results)]
    heading = title or _title(results, names)
    meta = []
    for ds, n in zip(results, names, strict=True):
        o = overview(ds)
        meta.append(f"{n}: {o['model']}; {o['nodes']} nodes; {o['frames']}; "
                    f"written by grainflow {o['version']}")
    parts = [
        ("explore", "Explore the run" if len(results) == 1 else "Explore the runs",
         _views(results, names)),
        ("summary", "Summary", summary_table(results, names)),
        ("ledger", "Mass ledger", _each(results, names, lambda ds, n: ledger_table(ds))),
        ("figures", "Figures", "".join(figure_blocks(results, names, heading))),
        ("scenario", "Scenario", _each(results, names, scenario_block)),
    ]
    html = page(heading, meta, parts, plotly_js())
    path = Path(path)
    with atomic_file(path, path.suffix) as tmp:
        tmp.write_text(html, encoding="utf-8")
    return path
