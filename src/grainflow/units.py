"""The units of a scenario: a length unit and a time unit, or the scenario's own scales.

The models are scale-free: a scenario's numbers are lengths and times in whatever units the
user means, and the results are in the same units. An optional ``[units]`` section names them
(``length = "m"``, ``time = "s"``); without it a result is nondimensional, in units of the
scenario's own length scale ``L`` and time scale ``T``.

A quantity has a dimension ``L^a T^b`` (:class:`Dimension`); :meth:`Units.cf` writes it as a
CF / UDUNITS unit string (``"m"``, ``"m2"``, ``"m3"``, ``"m s-1"``, ``"1"``) that ``cf_units``
and the CF-aware ``pint`` registry of ``cf_xarray`` parse, and :meth:`Units.scale` as the
nondimensional symbol a nondimensional result records (``"L2"``, ``"L T-1"``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LENGTH_UNITS", "NONDIMENSIONAL", "TIME_UNITS", "Dimension", "Units", "canonical"]

#: The length units a scenario may name: the symbol written to results, and other names of it.
LENGTH_UNITS: dict[str, tuple[str, ...]] = {
    "km": ("kilometre", "kilometer", "kilometres", "kilometers"),
    "m": ("metre", "meter", "metres", "meters"),
    "dm": ("decimetre", "decimeter"),
    "cm": ("centimetre", "centimeter", "centimetres", "centimeters"),
    "mm": ("millimetre", "millimeter", "millimetres", "millimeters"),
    "um": ("micrometre", "micrometer", "micron", "microns"),
    "ft": ("foot", "feet"),
    "in": ("inch", "inches"),
    "yd": ("yard", "yards"),
    "mi": ("mile", "miles"),
}
#: The time units a scenario may name, as :data:`LENGTH_UNITS`.
TIME_UNITS: dict[str, tuple[str, ...]] = {
    "s": ("second", "seconds", "sec"),
    "ms": ("millisecond", "milliseconds"),
    "min": ("minute", "minutes"),
    "h": ("hour", "hours", "hr"),
    "d": ("day", "days"),
}


def canonical(text: str, table: dict[str, tuple[str, ...]]) -> str | None:
    """The symbol of the unit ``text`` names in ``table`` (``"metre"`` -> ``"m"``), or ``None``."""
    name = text.strip()
    for symbol, others in table.items():
        if name == symbol or name.lower() in others:
            return symbol
    return None


@dataclass(frozen=True)
class Dimension:
    """The dimension ``L^length T^time`` of a quantity (``Dimension(1, -1)``: a speed)."""

    length: int = 0
    time: int = 0

    @property
    def is_one(self) -> bool:
        """Whether the quantity is a pure number (a slope, a count)."""
        return self.length == 0 and self.time == 0


def _product(factors: tuple[tuple[str, int], ...]) -> str:
    """``(("m", 1), ("s", -1))`` as ``"m s-1"``; ``"1"`` for no factor."""
    parts = [sym if p == 1 else f"{sym}{p}" for sym, p in factors if p != 0]
    return " ".join(parts) or "1"


@dataclass(frozen=True)
class Units:
    """The units of a run: ``length`` and ``time`` symbols, or ``None`` (nondimensional)."""

    length: str | None = None
    time: str | None = None

    @property
    def dimensional(self) -> bool:
        """Whether the run has real units (a ``[units]`` section)."""
        return self.length is not None and self.time is not None

    def cf(self, dim: Dimension) -> str:
        """The CF unit string of a quantity of dimension ``dim``: ``"m2"``, ``"m s-1"``; ``"1"``
        for every quantity of a nondimensional run."""
        if not self.dimensional:
            return "1"
        assert self.length is not None and self.time is not None
        return _product(((self.length, dim.length), (self.time, dim.time)))

    def scale(self, dim: Dimension) -> str:
        """The nondimensional unit of ``dim`` in the scenario's scales: ``"L2"``, ``"L T-1"``."""
        return _product((("L", dim.length), ("T", dim.time)))

    def shown(self, dim: Dimension) -> str:
        """The unit of ``dim`` for a reader: the CF string, or the scale of a nondimensional
        run (``"L2"``); ``""`` for a pure number."""
        if dim.is_one:
            return ""
        return self.cf(dim) if self.dimensional else self.scale(dim)


#: The units of a run without a ``[units]`` section.
NONDIMENSIONAL = Units()
