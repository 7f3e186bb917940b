"""The CF-1.10 side of a result: its global attributes, the masks of a 2-D table, and how
netCDF and Zarr compress it.

A result names its conventions (``Conventions = "CF-1.10"``), its ``title`` (the scenario's),
its ``history`` (when and by which command it was made), its ``source`` (grainflow's version
and the model) and ``references`` (the paper); every variable has ``units`` (CF unit strings,
:mod:`grainflow.units`), ``long_name`` and, where the CF standard-name table has one, a
``standard_name``; the coordinates ``x``, ``y``, ``time`` have ``axis``. A 2-D result also
holds its table and its walls (:func:`masks`). netCDF variables are compressed with zlib
(level 4), the layers chunked by frame; Zarr uses its default compressor. ``compress=False``
stores everything uncompressed (the command line's ``--no-compress``).
"""

from __future__ import annotations

import datetime
import sys
from typing import Any

import numpy as np

__all__ = ["CONVENTIONS", "REFERENCES", "command_line", "history_line", "masks", "netcdf_encoding",
           "zarr_encoding"]

CONVENTIONS = "CF-1.10"
REFERENCES = ("Khapalov and Lapin, Dynamic discrete models for the granular matter formation "
              "process")
#: zlib level of netCDF results.
ZLIB_LEVEL = 4
#: Variables of fewer values than this (the time series of a run, the masks of a small
#: table) are stored uncompressed in netCDF: each compressed one costs the file some
#: kilobytes of chunk index, more than zlib saves on them.
SMALL = 4096


def command_line() -> str:
    """This process's command line, as a shell would take it (``grainflow run pile.toml``)."""
    import shlex
    from pathlib import Path

    argv = list(sys.argv) or [""]
    prog = Path(argv[0]).name
    if prog in ("", "-c", "-m") or prog.endswith(".py"):
        prog = f"python {prog}".strip()
    return shlex.join([prog, *argv[1:]]) if argv[1:] else prog


def history_line(command: str) -> str:
    """A CF ``history`` entry: the UTC time and the command that made the result."""
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{when}: {command}"


def _flag(mask: np.ndarray, meanings: str, description: str) -> tuple[Any, ...]:
    attrs = {"flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": meanings,
             "long_name": description.split(":")[0], "description": description,
             "units": "1"}
    return (("y", "x"), np.asarray(mask, dtype=np.int8), attrs)


def masks(grid: Any) -> dict[str, tuple[Any, ...]]:
    """The masks of a 2-D table as variables on ``(y, x)``, ``int8`` flags 0/1: ``table`` (1 on
    the nodes that hold matter: neither off the table, on its border, nor a wall) and
    ``walls`` (1 on the walls); none for a 1-D table."""
    if getattr(grid, "ndim", 1) != 2:
        return {}
    return {
        "table": _flag(grid.active, "off_table on_table",
                       "table mask: 1 where a node holds matter (neither off the table, on its "
                       "border, nor a wall)"),
        "walls": _flag(grid.wall_mask, "open wall", "wall mask: 1 on the nodes that hold "
                       "matter back"),
    }


def _layered(ds: Any, name: Any) -> bool:
    dims = ds[name].dims
    return len(dims) > 1 and dims[0] == "time"


def netcdf_encoding(ds: Any, compress: bool = True) -> dict[str, dict[str, Any]]:
    """The netCDF encoding of ``ds``: zlib level 4 on the layers (``u``, ``v``: variables on
    ``time`` and the table), chunked one frame a chunk, and on every other variable of at
    least :data:`SMALL` values; none at all with ``compress=False`` (every variable stored
    contiguous, whatever encoding ``ds`` was read with)."""
    out: dict[str, dict[str, Any]] = {}
    for name in ds.variables:
        var = ds[name]
        if var.dtype.kind not in "biuf":
            continue
        layered = _layered(ds, name)
        if not compress or var.size == 0 or not (layered or var.size >= SMALL):
            out[str(name)] = {"zlib": False}
            continue
        enc: dict[str, Any] = {"zlib": True, "complevel": ZLIB_LEVEL}
        if layered:
            enc["chunksizes"] = (1, *var.shape[1:])
        out[str(name)] = enc
    return out


def zarr_encoding(ds: Any, chunk: int, compress: bool = True) -> dict[str, dict[str, Any]]:
    """The Zarr encoding of ``ds``: what is on ``time`` chunked ``chunk`` frames a chunk, with
    zarr's default compressor; no compressor at all with ``compress=False``."""
    out: dict[str, dict[str, Any]] = {}
    for name in ds.variables:
        enc: dict[str, Any] = {}
        if ds[name].dims[:1] == ("time",):
            enc["chunks"] = (chunk, *ds[name].shape[1:])
        if not compress:
            enc["compressors"] = None
        if enc:
            out[str(name)] = enc
    return out
