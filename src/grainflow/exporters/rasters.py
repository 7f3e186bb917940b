"""One frame of a 2-D result as a raster: a GeoTIFF (``rasterio``) or an ESRI ASCII grid.

Both are written north up (the first row is the largest ``y``), one cell per node, with the
result's cell size, origin and CRS: the geotransform is
``(x_0 - dx/2, dx, 0, y_max + dx/2, 0, -dx)``. An ASCII grid's CRS goes in the ``.prj`` file
beside it. Every file is written beside its place and moved there when complete.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from grainflow.errors import ExportError
from grainflow.exporters.frames import Frame, Georef
from grainflow.io import atomic_file

__all__ = ["DTYPES", "GEO_HINT", "write_ascii", "write_geotiff"]

#: The value types a raster may be written in.
DTYPES = ("float32", "float64")
#: What to install for the formats of the ``geo`` extra.
GEO_HINT = "pip install 'grainflow[geo]'"
#: Significant digits that give back every value of each type.
_DIGITS = {"float32": 9, "float64": 17}


def _dtype(dtype: str) -> str:
    if dtype not in DTYPES:
        raise ExportError(f"--dtype {dtype!r}: give {' or '.join(DTYPES)}")
    return dtype


def write_geotiff(path: Path, frame: Frame, geo: Georef, units: str,
                  dtype: str = "float32") -> list[Path]:
    """Write ``frame`` as a one-band GeoTIFF; return the files written.

    Notes
    -----
    The band holds the field at the nodes, north up; the geotransform and the CRS (WKT) are
    the result's. ``units`` is the band's unit.
    """
    dtype = _dtype(dtype)
    try:
        import rasterio
        from rasterio.transform import Affine
    except ImportError:
        raise ExportError(f"writing a GeoTIFF needs rasterio: {GEO_HINT}") from None
    data = np.ascontiguousarray(frame.values[::-1], dtype=dtype)
    rows, cols = data.shape
    gt = geo.north_up
    transform = Affine(gt[1], gt[2], gt[0], gt[4], gt[5], gt[3])
    with atomic_file(path, suffix=".tif") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NotGeoreferencedWarning for a result without a CRS
        with rasterio.open(tmp, "w", driver="GTiff", width=cols, height=rows, count=1,
                           dtype=dtype, crs=geo.crs, transform=transform) as dst:
            dst.write(data, 1)
            dst.set_band_description(1, frame.field)
            if units:
                dst.units = (units,)
            dst.update_tags(time=repr(frame.time), field=frame.field)
    return [path]


def write_ascii(path: Path, frame: Frame, geo: Georef, dtype: str = "float64") -> list[Path]:
    """Write ``frame`` as an ESRI ASCII grid (and its CRS as ``.prj`` beside it, if it has
    one); return the files written.

    Notes
    -----
    The header gives ``xllcorner = x_0 - dx/2``, ``yllcorner = y_0 - dx/2`` and
    ``cellsize = dx``; the rows follow, north first, each value with the digits that give it
    back (9 for float32, 17 for float64).
    """
    digits = _DIGITS[_dtype(dtype)]
    data = np.asarray(frame.values[::-1], dtype=dtype)
    rows, cols = data.shape
    h = geo.dx
    header = (f"ncols {cols}\nnrows {rows}\nxllcorner {float(geo.x[0]) - h / 2!r}\n"
              f"yllcorner {float(geo.y[0]) - h / 2!r}\ncellsize {h!r}\n")
    written = []
    with atomic_file(path) as tmp:
        with tmp.open("w", encoding="ascii") as fh:
            fh.write(header)
            np.savetxt(fh, data, fmt=f"%.{digits}g")
        if geo.crs is not None:
            prj = path.with_suffix(".prj")
            with atomic_file(prj) as tmp_prj:
                tmp_prj.write_text(geo.crs + "\n", encoding="utf-8")
            written.append(prj)
    return [path, *written]
