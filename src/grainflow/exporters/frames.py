"""What an export reads off a result: the frame nearest a time, a field, the georeference.

A result's nodes are the centres of square cells of side ``dx``; rasters are written north up
(first row the largest ``y``), so their geotransform is
``(x_0 - dx/2, dx, 0, y_max + dx/2, 0, -dx)``. The CRS is the ``crs_wkt`` of the result's
``spatial_ref`` variable (a run on a grid taken from a raster, ``[grid] from``), if it has one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from grainflow.errors import ExportError
from grainflow.fields import unit_text

__all__ = ["FIELD_NAMES", "Frame", "Georef", "georef", "pick_frame", "units_of"]

#: The fields an export can write: the two layers and their sum, the surface of the pile.
FIELD_NAMES = ("u", "v", "surface")


@dataclass(frozen=True)
class Frame:
    """One saved frame of a result: its index, its time and the field asked for."""

    index: int
    time: float
    asked: float | None
    field: str
    values: np.ndarray

    def describe(self) -> str:
        """``"surface u+v at t=9.98 (the saved frame nearest t=10)"``, for messages."""
        name = {"surface": "surface u+v", "u": "standing layer u", "v": "rolling layer v"}
        which = (" (the last saved frame)" if self.asked is None
                 else f" (the saved frame nearest t={self.asked:g})")
        return f"{name[self.field]} at t={self.time:g}{which}"


@dataclass(frozen=True)
class Georef:
    """Where a 2-D result's nodes lie: cell side, node coordinates, CRS."""

    dx: float
    x: np.ndarray
    y: np.ndarray
    crs: str | None

    @property
    def north_up(self) -> tuple[float, float, float, float, float, float]:
        """The GDAL geotransform of the field written north up."""
        h = self.dx
        return (float(self.x[0]) - h / 2, h, 0.0, float(self.y[-1]) + h / 2, 0.0, -h)


def field_values(ds: Any, index: int, field: str) -> np.ndarray:
    """``u``, ``v`` or ``u + v`` of frame ``index``, float64."""
    if field not in FIELD_NAMES:
        raise ExportError(f"--field {field!r}: give one of {', '.join(FIELD_NAMES)}")
    if field == "surface":
        return np.asarray(ds["u"][index].values + ds["v"][index].values, dtype=np.float64)
    return np.asarray(ds[field][index].values, dtype=np.float64)


def pick_frame(ds: Any, time: float | None, field: str) -> Frame:
    """The saved frame nearest ``time`` (the last for ``None``) and its ``field``."""
    times = np.asarray(ds["time"].values, dtype=np.float64)
    if times.size == 0:
        raise ExportError("the result holds no saved frame")
    if time is None:
        index = times.size - 1
    else:
        if not math.isfinite(time):
            raise ExportError(f"--time {time}: give a finite time")
        index = int(np.argmin(np.abs(times - time)))
    return Frame(index, float(times[index]), time, field, field_values(ds, index, field))


def georef(ds: Any, what: str) -> Georef:
    """The georeference of a 2-D result; ``what`` (a format) is refused on a 1-D one."""
    if "y" not in ds["u"].dims:
        raise ExportError(f"{what} needs a 2-D result; a 1-D result exports .csv (the "
                          "diagnostics, or with --profile the profile at --time)")
    x = np.asarray(ds["x"].values, dtype=np.float64)
    y = np.asarray(ds["y"].values, dtype=np.float64)
    dx = float(x[1] - x[0])
    crs = None
    if "spatial_ref" in ds.variables:
        crs = ds["spatial_ref"].attrs.get("crs_wkt") or ds["spatial_ref"].attrs.get("spatial_ref")
    return Georef(dx, x, y, crs)


def units_of(ds: Any, name: str) -> str:
    """The unit string of variable ``name`` in ``ds`` (:func:`grainflow.fields.unit_text`:
    its ``units``, its ``scale`` in a nondimensional result, ``"L2"``), ``""`` for a name the
    field table does not hold."""
    return unit_text(name, ds) or ""
