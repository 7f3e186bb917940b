"""The words of every figure: axis labels from the field table, units and Greek letters
typeset, and the headings that name a run's model and parameters.

Every axis label of a field goes through :func:`axis_label`, which takes the words from
:func:`grainflow.fields.label` and the units from the dataset's own attributes when it has
them (so a result in metres and seconds is labelled ``[m]`` and ``[s]``), else from the field
table. :func:`typeset` turns the plain words into matplotlib's mathtext: ``alpha`` into α,
``u+v`` into an italic *u+v*, ``L^2`` into L².
"""

from __future__ import annotations

import re
from typing import Any

from grainflow.fields import unit
from grainflow.fields import words as field_words

__all__ = ["GREEK", "axis_label", "heading", "parameters", "typeset", "typeset_units"]

#: The parameters named in headings, with their letters.
GREEK: dict[str, str] = {"alpha": "α", "beta": "β", "gamma": "γ"}

#: Symbols of the fields whose names are longer than their symbol.
_SYMBOLS: dict[str, str] = {"time": "t"}

# the symbols written in italics where they stand as words of their own
_MATH_WORD = re.compile(r"(?<![\w$+])(u\+v|u|v|f|t|x|y)(?![\w$+])")
_GREEK_WORD = re.compile(r"\b(alpha|beta|gamma)\b")


def typeset_units(units: str) -> str:
    """Units as mathtext: ``"L^2"`` -> ``"L$^{2}$"``, ``"1"`` (dimensionless) -> ``""``."""
    units = units.strip()
    if units in ("", "1"):
        return ""
    return re.sub(r"\^\(?(-?\d+(?:\.\d+)?)\)?", r"$^{\1}$", units)


def typeset(text: str) -> str:
    """Plain words as mathtext: Greek parameters as letters, the symbols ``u``, ``v``,
    ``u+v``, ``f``, ``t``, ``x``, ``y`` in italics where they stand as words of their own."""
    text = _GREEK_WORD.sub(lambda m: GREEK[m.group(1)], text)
    return _MATH_WORD.sub(lambda m: f"${m.group(1)}$", text)


def axis_label(name: str, ds: Any = None, what: str | None = None) -> str:
    """The axis label of field ``name``, typeset: ``"standing layer $u$ [L]"``, ``"time $t$
    [s]"`` (units from ``ds[name].attrs["units"]`` when set).

    ``what`` replaces the words (``axis_label("u", ds, "height")`` -> ``"height [L]"``): a
    quantity measured in the field's units that is not a field of its own.
    """
    text = field_words(name) if what is None else what
    if what is None and name in _SYMBOLS and not text.endswith(f" {_SYMBOLS[name]}"):
        text = f"{text} {_SYMBOLS[name]}"
    units = typeset_units(unit(name, ds))
    words = typeset(text)
    origin = _origin(name, ds)
    if origin is not None and what is None:  # coordinates counted from a far-off origin
        words = f"{words} − {origin:.10g}"
    return f"{words} [{units}]" if units else words


def _origin(name: str, ds: Any) -> float | None:
    """The ``origin`` a figure's coordinate ``name`` is counted from
    (:func:`grainflow.viz.common.local`), or ``None``."""
    if ds is None or name not in ("x", "y"):
        return None
    try:
        origin = ds[name].attrs.get("origin")
    except (KeyError, AttributeError):
        return None
    return None if origin is None else float(origin)


def parameters(ds: Any) -> str:
    """``"α = 1, β = 0.5, γ = 1"``: the model's parameters in a result's attributes."""
    a = ds.attrs
    parts = []
    for k in GREEK:
        if k in a:
            text = f"{GREEK[k]} = {float(a[k]):.4g}"
            if k == "alpha" and "repose_angle" in a:  # given as an angle of repose
                text += f" ({float(a['repose_angle']):g}°)"
            parts.append(text)
    return ", ".join(parts)


def heading(ds: Any, title: str, width: int | None = 100) -> str:
    """``title: model (α = 1, β = 0.5, γ = 1)``, on two lines when longer than ``width``
    characters (``None``: always one line)."""
    params = parameters(ds)
    name = str(ds.attrs.get("model", ""))
    model = f"{name} ({params})" if params else name
    if not title:
        return model
    one_line = f"{title}: {model}"
    return one_line if width is None or len(one_line) <= width else f"{title}\n{model}"
