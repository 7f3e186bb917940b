"""The declared fields of grainflow: one table of every variable's dimension and meaning.

This table drives the output attributes of every dataset grainflow writes, the axis labels of
its plots and the names a scenario may set in ``[initial]`` and ``[source]``. A field has a
dimension in lengths and times (:class:`grainflow.units.Dimension`), per dimension of the table
where the two differ: the 1-D ``mass`` is an area (per unit width of the table), the 2-D one a
volume. The units written follow from the run's :class:`grainflow.units.Units` (``"m"``,
``"m2"``, ``"m3"``, ``"m s-1"``, ``"1"``; every quantity ``"1"`` in a nondimensional run, with
its dimension in the scenario's scales ``L``, ``T`` in the ``scale`` attribute).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from grainflow.units import NONDIMENSIONAL, Dimension, Units

__all__ = ["FIELDS", "Field", "attributes", "label", "unit"]

LENGTH, TIME, ONE = Dimension(1), Dimension(0, 1), Dimension()
AREA, VOLUME, SPEED = Dimension(2), Dimension(3), Dimension(1, -1)


@dataclass(frozen=True)
class Field:
    """Metadata of one variable: its dimension on a 1-D table and on a 2-D one."""

    name: str
    dim_1d: Dimension
    dim_2d: Dimension
    long_name: str
    description: str
    standard_name: str | None = None

    def dimension(self, ndim: int) -> Dimension:
        """The field's dimension on a table of ``ndim`` dimensions."""
        return self.dim_2d if ndim == 2 else self.dim_1d


def _field(name: str, dim: Dimension | tuple[Dimension, Dimension], long_name: str,
           description: str, standard_name: str | None = None) -> Field:
    one, two = dim if isinstance(dim, tuple) else (dim, dim)
    return Field(name, one, two, long_name, description, standard_name)


#: The integral of a height over the table: an area per unit width in 1-D, a volume in 2-D.
_INTEGRAL = (AREA, VOLUME)

_TABLE = [
    _field("u", LENGTH, "standing layer", "height of the sand at rest"),
    _field("v", LENGTH, "rolling layer", "thickness of the layer rolling on top of u"),
    _field("f", SPEED, "source", "rate at which matter is poured onto the rolling layer"),
    _field("x", LENGTH, "x", "position along the table"),
    _field("y", LENGTH, "y", "position across the table"),
    _field("time", TIME, "time", "simulated time", "time"),
    _field("mass", _INTEGRAL, "total mass",
           "integral of u+v over the table (per unit width in 1-D)"),
    _field("max_height", LENGTH, "max of u+v", "largest total height"),
    _field("max_slope", ONE, "max one-sided slope of u", "largest |one-sided difference of u|"),
    _field("inflow", _INTEGRAL, "cumulative inflow", "matter added by the source since t=0"),
    _field("outflow", _INTEGRAL, "cumulative outflow",
           "matter that left over the table's edge"),
    _field("ledger_error", _INTEGRAL, "mass ledger error",
           "mass(t) - mass(0) - inflow(t) + outflow(t); zero for a conservative model"),
    _field("steps", ONE, "accepted steps", "accepted steps since t=0"),
    _field("footprint", AREA, "footprint", "area where u+v > 0"),
    _field("steepest_slope", ONE, "max slope of u in 16 directions",
           "largest slope of u along the axes, the diagonals and the knight's moves"),
    _field("volume", VOLUME, "volume", "integral of u+v over the table"),
]

FIELDS: dict[str, Field] = {f.name: f for f in _TABLE}

#: The CF axis of each coordinate.
AXES = {"x": "X", "y": "Y", "time": "T"}


def attributes(name: str, ndim: int, units: Units = NONDIMENSIONAL) -> dict[str, str]:
    """The attributes of the variable ``name`` in a result on a table of ``ndim`` dimensions:
    ``units`` (a CF unit string), ``long_name``, ``description``, the ``standard_name`` where
    the CF table has one (and the units are of its dimension), ``axis`` on coordinates, and
    ``scale`` (the dimension in the scenario's scales, ``"L2"``) where a nondimensional run
    writes ``units = "1"`` for a quantity that has a dimension."""
    f = FIELDS[name]
    dim = f.dimension(ndim)
    out = {"units": units.cf(dim), "long_name": f.long_name, "description": f.description}
    if f.standard_name is not None and (units.dimensional or dim.is_one):
        # a standard name fixes the dimension of the units: "1" is not a time
        out["standard_name"] = f.standard_name
    if name in AXES:
        out["axis"] = AXES[name]
    if not units.dimensional and not dim.is_one:
        out["scale"] = units.scale(dim)
    return out


_POWER = re.compile(r"(?<=[A-Za-z])(-?\d+)")
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _pretty(text: str) -> str:
    """A unit string for a figure: ``"m s-1"`` as ``"m s⁻¹"``, ``"L2"`` as ``"L²"``."""
    return _POWER.sub(lambda m: m.group(1).translate(_SUPERSCRIPT), text)


def unit_text(name: str, ds: Any = None) -> str | None:
    """The unit string of ``name`` as ``ds`` (a result) writes it: its ``units``, or its
    ``scale`` in a nondimensional result (``"L2"``); ``"1"`` for a pure number. Without ``ds``
    (or for an older result without units) the field's nondimensional scale in the dimension of
    ``ds`` (1-D without it); ``None`` for a name the table does not hold."""
    attrs: dict[str, Any] = {}
    if ds is not None and name in getattr(ds, "variables", ()):
        attrs = dict(ds[name].attrs)
    units = attrs.get("units")
    if (units is None or str(units) == "1") and "scale" in attrs:
        return str(attrs["scale"])
    if units is not None:
        return str(units)
    f = FIELDS.get(name)
    if f is None:
        return None
    ndim = 2 if ds is not None and "y" in getattr(ds, "dims", ()) else 1
    return NONDIMENSIONAL.scale(f.dimension(ndim))


def unit(name: str, ds: Any = None) -> str:
    """The unit of ``name`` for a figure (:func:`unit_text`, with powers as superscripts:
    ``"L²"``, ``"m s⁻¹"``); ``""`` for a pure number."""
    text = unit_text(name, ds)
    return "" if text is None or text == "1" else _pretty(text)


def words(name: str) -> str:
    """What a label calls field ``name``: ``"standing layer u"``, ``"total mass"``.

    Symbols of one letter (``u``, ``v``, ``f``) follow the long name; longer names do not.
    """
    f = FIELDS[name]
    if f.long_name == name or len(name) > 1:
        return f.long_name
    return f"{f.long_name} {name}"


def label(name: str, ds: Any = None) -> str:
    """Plot label of a field, with the unit of ``ds`` (:func:`unit`): ``"x [m]"``,
    ``"standing layer u [L]"``, ``"total mass [m³]"``; no brackets for a pure number."""
    text = unit(name, ds)
    return f"{words(name)} [{text}]" if text else words(name)
