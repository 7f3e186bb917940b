"""Rasters as scenario inputs: GeoTIFF (``.tif``, ``.tiff``) and ESRI ASCII grids (``.asc``).

A raster's cells are grainflow's nodes: a raster of ``C`` columns and ``R`` rows is a grid of
``nx = C - 1`` by ``ny = R - 1`` square cells of the raster's cell size, whose node ``(0, 0)``
is the centre of the raster's lower-left cell (``[grid] from``). Rasters are stored north up
(their first row is the northernmost); they are read into grainflow's order, rows of
increasing ``y``. A cell holding the raster's nodata value (or NaN, or masked out) is
*invalid*: it is off the table, and its value is read as 0.

Files are checked before they are read, as every input (:mod:`grainflow.readers`): a regular
file, of the type its name says (the first bytes), with at most :data:`MAX_RASTER_CELLS`
cells that fit in the memory this process may use. Every problem is one line (a
:class:`~grainflow.errors.ScenarioError`) naming the file.

A GeoTIFF is read with ``rasterio`` (``pip install 'grainflow[geo]'``), which also gives its
coordinate reference system as WKT; an ASCII grid is read here, its CRS from the ``.prj`` file
beside it, if there is one.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError, one_line
from grainflow.limits import available, size_text
from grainflow.readers import check_regular, open_regular

__all__ = [
    "MAX_RASTER_CELLS",
    "RASTER_SUFFIXES",
    "Raster",
    "is_raster_path",
    "read_raster",
]

#: Most cells of a raster input (8192 x 8192).
MAX_RASTER_CELLS = 1 << 26
#: The names of raster files.
RASTER_SUFFIXES = (".tif", ".tiff", ".asc")
#: Bytes per cell while a raster is read (its values, a float64 copy, the mask, slack).
_BYTES_PER_CELL = 32
#: Largest ``.prj`` file beside an ASCII grid.
_MAX_PRJ_BYTES = 1 << 16
#: Relative tolerance of "the same cell size" and "the same origin" (in cells).
_TOL = 1e-6
_TIFF_SIGNATURES = (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")
GEO_HINT = "pip install 'grainflow[geo]'"


@dataclass(frozen=True)
class Raster:
    """A raster read into grainflow's order (rows of increasing ``y``).

    Attributes
    ----------
    values
        The cells' values, float64, shape ``(rows, columns)``; 0 where :attr:`valid` is false.
    valid
        Where the raster has data (false at nodata cells: they are off the table).
    cell
        The side of a (square) cell, or ``None`` for a TIFF without georeferencing.
    origin
        The centre of the lower-left cell, ``(x_0, y_0)``.
    crs
        The coordinate reference system as WKT, or ``None``.
    """

    values: np.ndarray
    valid: np.ndarray
    cell: float | None
    origin: tuple[float, float]
    crs: str | None

    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)``."""
        return (int(self.values.shape[0]), int(self.values.shape[1]))

    def describe(self) -> str:
        """``"40 x 30 cells of 0.5"`` (columns by rows), for messages."""
        rows, cols = self.shape
        size = "" if self.cell is None else f" of {self.cell:.6g}"
        return f"{cols} x {rows} cells{size}"


def is_raster_path(spec: Any) -> bool:
    """Whether a scenario value names a raster file (by its suffix)."""
    return isinstance(spec, str) and spec.strip().lower().endswith(RASTER_SUFFIXES)


def read_raster(path: Path, where: str) -> Raster:
    """The raster at ``path`` (a GeoTIFF or an ESRI ASCII grid, by its suffix).

    Raises
    ------
    ScenarioError
        For a file that is not a regular file, not a raster, too large, of cells that are
        not square, rotated, of more than one band or of values that are not real numbers.
    """
    if path.suffix.lower() == ".asc":
        return _read_ascii(path, where)
    return _read_geotiff(path, where)


def _subject(path: Path, where: str) -> str:
    return f"{where}: {str(path)!r}"


def _check_cells(cols: int, rows: int, path: Path, where: str) -> None:
    """Refuse a raster too large to read, before its values are."""
    cells = cols * rows
    if cols < 1 or rows < 1:
        raise ScenarioError(f"{_subject(path, where)} declares {cols} x {rows} cells")
    if cells > MAX_RASTER_CELLS:
        raise ScenarioError(f"{_subject(path, where)} is a raster of {cols} x {rows} cells; a "
                            f"raster input may have at most {MAX_RASTER_CELLS}")
    memory = available()
    need = cells * _BYTES_PER_CELL
    if need > memory.free:
        raise ScenarioError(f"{where}: reading the {cols} x {rows} raster {str(path)!r} needs "
                            f"{size_text(need)}; {memory.text}")


def _square(dx: float, dy: float, path: Path, where: str) -> float:
    if not (math.isfinite(dx) and math.isfinite(dy) and dx > 0 and dy > 0):
        raise ScenarioError(f"{_subject(path, where)} has cells of {dx:.6g} x {dy:.6g}; a cell "
                            "size must be a positive number")
    if abs(dx - dy) > _TOL * max(dx, dy):
        raise ScenarioError(f"{_subject(path, where)} has cells that are not square "
                            f"({dx:.6g} along x, {dy:.6g} along y); grainflow's cells are")
    return dx


# GeoTIFF --------------------------------------------------------------------------------------
def _rasterio(path: Path, where: str) -> Any:
    try:
        import rasterio
    except ImportError:
        raise ScenarioError(f"{where}: reading the GeoTIFF {str(path)!r} needs rasterio: "
                            f"{GEO_HINT}") from None
    return rasterio


def _read_geotiff(path: Path, where: str) -> Raster:
    with open_regular(path, where) as (fh, _size):
        head = fh.read(4)
    if head not in _TIFF_SIGNATURES:
        what = "an empty file" if not head else f"it starts with {head!r}"
        raise ScenarioError(f"{_subject(path, where)} is not a GeoTIFF ({what})")
    rasterio = _rasterio(path, where)
    from grainflow.readers import _dtype_problem

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # NotGeoreferencedWarning: said below instead
            with rasterio.open(path) as src:
                cols, rows, bands = int(src.width), int(src.height), int(src.count)
                if bands != 1:
                    raise ScenarioError(f"{_subject(path, where)} holds {bands} bands; give a "
                                        "raster of one band")
                problem = _dtype_problem(np.dtype(src.dtypes[0]))
                if problem is not None:
                    raise ScenarioError(f"{_subject(path, where)} holds {problem}; give real "
                                        "numbers")
                _check_cells(cols, rows, path, where)
                t = src.transform
                georeferenced = src.crs is not None or not t.is_identity
                crs = src.crs.to_wkt() if src.crs is not None else None
                data = src.read(1, masked=True)
    except ScenarioError:
        raise
    except Exception as exc:  # rasterio's errors (RasterioIOError, CPLE_*) and GDAL's
        raise ScenarioError(f"{where}: cannot read {str(path)!r} as a GeoTIFF "
                            f"({one_line(exc, 120)})") from None
    values = np.array(np.ma.getdata(data), dtype=np.float64)
    valid = ~np.ma.getmaskarray(data) & ~np.isnan(values)
    if not georeferenced:  # a plain TIFF: its first row is the top (largest y), unit cells
        return _placed(values, valid, 1.0, -1.0, 0.0, float(rows), None, None)
    if t.b != 0 or t.d != 0:
        raise ScenarioError(f"{_subject(path, where)} is rotated (its geotransform has the "
                            f"terms {t.b:.6g}, {t.d:.6g}); give a north-up raster")
    cell = _square(abs(t.a), abs(t.e), path, where)
    return _placed(values, valid, t.a, t.e, t.c, t.f, cell, crs)


def _placed(values: np.ndarray, valid: np.ndarray, a: float, e: float, left: float,
            top: float, cell: float | None, crs: str | None) -> Raster:
    """The raster in rows of increasing y and columns of increasing x, with its lower-left
    cell centre; ``a``, ``e``, ``left``, ``top`` as in a geotransform (``e < 0``: north up)."""
    rows, cols = values.shape
    if e < 0:  # north up: the first row is the largest y
        values, valid = values[::-1], valid[::-1]
    if a < 0:
        values, valid = values[:, ::-1], valid[:, ::-1]
    xs = (left + a * 0.5, left + a * (cols - 0.5))
    ys = (top + e * 0.5, top + e * (rows - 0.5))
    values = np.ascontiguousarray(np.where(valid, values, 0.0))
    return Raster(values, np.ascontiguousarray(valid), cell, (min(xs), min(ys)), crs)


# ESRI ASCII grid ------------------------------------------------------------------------------
_ASC_KEYS = ("ncols", "nrows", "xllcorner", "yllcorner", "xllcenter", "yllcenter",
             "cellsize", "dx", "dy", "nodata_value")


def _asc_header(fh: Any, path: Path, where: str) -> tuple[dict[str, float], bytes]:
    """The header's keys (lower case) and the first line of values after it."""
    header: dict[str, float] = {}
    for _ in range(len(_ASC_KEYS) + 1):
        line = fh.readline(256)
        words = line.split()
        if not words:
            if not line:
                break
            continue
        key = words[0].decode("ascii", "replace").lower()
        if key not in _ASC_KEYS:
            if not header:
                raise ScenarioError(f"{_subject(path, where)} is not an ESRI ASCII grid (it "
                                    f"starts with {line[:20]!r}, not 'ncols')")
            return header, line
        try:
            if len(words) != 2:
                raise ValueError
            header[key] = float(words[1])
        except ValueError:
            raise ScenarioError(f"{_subject(path, where)}: the header line {line[:40]!r} is "
                                "not 'key value'") from None
    return header, b""


def _asc_geometry(header: dict[str, float], path: Path, where: str
                  ) -> tuple[int, int, float, float, float]:
    """``(cols, rows, cell, x of the left edge, y of the bottom edge)`` of an ASCII grid."""
    for key in ("ncols", "nrows"):
        if key not in header:
            raise ScenarioError(f"{_subject(path, where)} is not an ESRI ASCII grid (no "
                                f"'{key}' in its header)")
    cols, rows = header["ncols"], header["nrows"]
    if cols != int(cols) or rows != int(rows):
        raise ScenarioError(f"{_subject(path, where)} declares {cols:g} x {rows:g} cells")
    if "cellsize" in header:
        dx = dy = header["cellsize"]
    elif "dx" in header and "dy" in header:
        dx, dy = header["dx"], header["dy"]
    else:
        raise ScenarioError(f"{_subject(path, where)} has no 'cellsize' in its header")
    cell = _square(dx, dy, path, where)
    corners = []
    for axis in ("x", "y"):
        if f"{axis}llcorner" in header:
            corners.append(header[f"{axis}llcorner"])
        elif f"{axis}llcenter" in header:
            corners.append(header[f"{axis}llcenter"] - cell / 2)
        else:
            raise ScenarioError(f"{_subject(path, where)} has no '{axis}llcorner' in its "
                                "header")
    if not all(math.isfinite(c) for c in corners):
        raise ScenarioError(f"{_subject(path, where)} places its lower-left corner at "
                            f"{corners}, not a finite point")
    return int(cols), int(rows), cell, corners[0], corners[1]


def _read_ascii(path: Path, where: str) -> Raster:
    # at most about 40 characters a value: the size is bounded before anything is parsed
    with open_regular(path, where, 40 * MAX_RASTER_CELLS + 4096, "a raster") as (fh, _size):
        header, first = _asc_header(fh, path, where)
        cols, rows, cell, left, bottom = _asc_geometry(header, path, where)
        _check_cells(cols, rows, path, where)
        try:
            text = first + fh.read()
        except OSError as exc:
            raise ScenarioError(f"{where}: cannot read {str(path)!r} ({exc.strerror})") from None
    try:
        flat = np.array(text.split(), dtype=np.float64)
    except ValueError as exc:
        raise ScenarioError(f"{_subject(path, where)} holds a value that is not a number "
                            f"({one_line(exc, 80)})") from None
    if flat.size != cols * rows:
        raise ScenarioError(f"{_subject(path, where)} holds {flat.size} values, its header "
                            f"declares {cols} x {rows} = {cols * rows}")
    values = flat.reshape(rows, cols)
    valid = ~np.isnan(values)
    if "nodata_value" in header:
        valid &= values != header["nodata_value"]
    crs = _read_prj(path.with_suffix(".prj"), where)
    return _placed(values, valid, cell, -cell, left, bottom + rows * cell, cell, crs)


def _read_prj(path: Path, where: str) -> str | None:
    """The WKT of the ``.prj`` file beside an ASCII grid, or ``None`` if there is none."""
    if not path.exists():
        return None
    check_regular(path, where, _MAX_PRJ_BYTES, "a .prj file")
    try:
        text = path.read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{where}: cannot read {str(path)!r} ({one_line(exc, 80)})") from None
    return text or None
