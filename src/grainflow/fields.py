"""The declared fields of grainflow: one table of every variable's name, units and meaning.

This table drives the output attributes of every dataset grainflow writes, the axis labels of
its plots and the names a scenario may set in ``[initial]`` and ``[source]``. Lengths and
heights share one length unit ``L``, times one time unit ``T`` (the scenario's own units).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FIELDS", "Field", "label"]


@dataclass(frozen=True)
class Field:
    """Metadata of one variable."""

    name: str
    units: str
    long_name: str
    description: str


_TABLE = [
    Field("u", "L", "standing layer", "height of the sand at rest"),
    Field("v", "L", "rolling layer", "thickness of the layer rolling on top of u"),
    Field("f", "L/T", "source", "rate at which matter is poured onto the rolling layer"),
    Field("x", "L", "x", "position along the table"),
    Field("y", "L", "y", "position across the table"),
    Field("time", "T", "time", "simulated time"),
    Field("mass", "L^2", "total mass", "integral of u+v over the table (L^3 in 2-D)"),
    Field("max_height", "L", "max of u+v", "largest total height"),
    Field("max_slope", "1", "max one-sided slope of u", "largest |one-sided difference of u|"),
    Field("inflow", "L^2", "cumulative inflow", "matter added by the source since t=0"),
    Field("outflow", "L^2", "cumulative outflow", "matter that left over the table's edge"),
    Field(
        "ledger_error",
        "L^2",
        "mass ledger error",
        "mass(t) - mass(0) - inflow(t) + outflow(t); zero for a conservative model",
    ),
    Field("steps", "1", "accepted steps", "accepted steps since t=0"),
    Field("footprint", "L^2", "footprint", "area where u+v > 0"),
    Field("steepest_slope", "1", "max slope of u in 16 directions",
          "largest slope of u along the axes, the diagonals and the knight's moves"),
    Field("volume", "L^3", "volume", "integral of u+v over the table"),
]

FIELDS: dict[str, Field] = {f.name: f for f in _TABLE}


def label(name: str) -> str:
    """Plot label of a field: ``"standing layer u [L]"``, ``"total mass [L^2]"``.

    Symbols of one letter (``u``, ``v``, ``f``) follow the long name; longer names do not.
    """
    f = FIELDS[name]
    if f.long_name == name or len(name) > 1:
        return f"{f.long_name} [{f.units}]"
    return f"{f.long_name} {name} [{f.units}]"
