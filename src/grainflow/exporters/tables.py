"""A result as CSV: its diagnostics on ``time``, or the profile of one frame.

The header names every column with its unit in brackets, ``time [T]``, ``mass [L^2]``: the
``units`` attribute of the result's variable, else the field table's
(:data:`grainflow.fields.FIELDS`). Numbers are written with the digits that give them back.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.exporters.frames import Frame, field_values, units_of
from grainflow.io import atomic_file

__all__ = ["diagnostics_columns", "write_diagnostics", "write_profile"]


def _heading(ds: Any, name: str, units_from: str | None = None) -> str:
    units = units_of(ds, units_from or name)
    return f"{name} [{units}]" if units else name


def _number(value: Any) -> str:
    if isinstance(value, np.integer | int):
        return str(int(value))
    return repr(float(value))


def diagnostics_columns(ds: Any) -> list[str]:
    """The variables on ``time`` alone, in the result's order."""
    return [str(k) for k, da in ds.data_vars.items() if da.dims == ("time",)]


def _write(path: Path, header: list[str], columns: list[np.ndarray]) -> list[Path]:
    with atomic_file(path) as tmp:
        with tmp.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for row in zip(*columns, strict=True):
                writer.writerow([_number(v) for v in row])
    return [path]


def write_diagnostics(path: Path, ds: Any) -> list[Path]:
    """Write the diagnostics: one row per saved frame, ``time`` first."""
    names = diagnostics_columns(ds)
    header = [_heading(ds, "time"), *(_heading(ds, n) for n in names)]
    columns = [np.asarray(ds["time"].values), *(np.asarray(ds[n].values) for n in names)]
    return _write(path, header, columns)


def write_profile(path: Path, ds: Any, frame: Frame) -> list[Path]:
    """Write ``frame`` node by node: ``time``, ``x`` (and ``y``), ``u``, ``v``, ``surface``."""
    u = field_values(ds, frame.index, "u")
    v = field_values(ds, frame.index, "v")
    if u.ndim == 2:
        yy, xx = np.meshgrid(ds["y"].values, ds["x"].values, indexing="ij")
        coords = {"x": xx.ravel(), "y": yy.ravel()}
    else:
        coords = {"x": np.asarray(ds["x"].values)}
    header = [_heading(ds, "time"), *(_heading(ds, c) for c in coords),
              _heading(ds, "u"), _heading(ds, "v"), _heading(ds, "surface", "u")]
    time = np.full(u.size, frame.time)
    columns = [time, *coords.values(), u.ravel(), v.ravel(), (u + v).ravel()]
    return _write(path, header, columns)
