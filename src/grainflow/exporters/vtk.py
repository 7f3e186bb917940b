"""2-D results for ParaView: VTK structured grids of the saved frames.

* ``.pvd``: every saved frame, a ParaView collection ``NAME.pvd`` of the XML structured grids
  ``NAME/NAME_0000.vts``, ... (one per frame, with its time); ParaView opens the ``.pvd`` as
  a time series.
* ``.vts``: one frame as an XML structured grid.
* ``.vtk``: one frame as a legacy VTK structured grid (binary).

The grid's points are the nodes ``(x, y, 0)`` in the result's coordinates; the point data
are ``u``, ``v`` and ``surface = u + v`` (ParaView's *Warp By Scalar* on ``surface`` shows the
pile in relief). Each file holds its time as the field data ``TimeValue`` (``.vts``) or
``TIME`` (``.vtk``). The files are written in the VTK formats' documented layouts
(https://vtk.org/wp-content/uploads/2015/04/file-formats.pdf) without the VTK library.
"""

from __future__ import annotations

import base64
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.exporters.frames import Georef, field_values
from grainflow.io import atomic_file

__all__ = ["write_pvd", "write_vtk", "write_vts"]

_NAMES = ("u", "v", "surface")


def _points(geo: Georef) -> np.ndarray:
    """The nodes as ``(x, y, 0)``, x fastest (VTK's order, and the arrays' ``[k, i]``)."""
    yy, xx = np.meshgrid(geo.y, geo.x, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)


def _b64(values: np.ndarray) -> str:
    """VTK's inline ``binary`` data: the byte count (UInt64) and the bytes, little-endian,
    each base64-encoded."""
    data = np.ascontiguousarray(values, dtype="<f8").tobytes()
    head = np.array([len(data)], dtype="<u8").tobytes()
    return (base64.b64encode(head) + base64.b64encode(data)).decode("ascii")


def _vts_text(ds: Any, index: int, geo: Georef) -> str:
    ny, nx = len(geo.y) - 1, len(geo.x) - 1
    extent = f"0 {nx} 0 {ny} 0 0"
    time = float(ds["time"].values[index])
    arrays = "".join(
        f'        <DataArray type="Float64" Name="{name}" format="binary">'
        f"{_b64(field_values(ds, index, name))}</DataArray>\n"
        for name in _NAMES
    )
    return (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="StructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n'
        f'  <StructuredGrid WholeExtent="{extent}">\n'
        "    <FieldData>\n"
        '      <DataArray type="Float64" Name="TimeValue" NumberOfTuples="1" format="ascii">'
        f"{time!r}</DataArray>\n"
        "    </FieldData>\n"
        f'    <Piece Extent="{extent}">\n'
        '      <PointData Scalars="surface">\n'
        f"{arrays}"
        "      </PointData>\n"
        "      <Points>\n"
        '        <DataArray type="Float64" NumberOfComponents="3" format="binary">'
        f"{_b64(_points(geo))}</DataArray>\n"
        "      </Points>\n"
        "    </Piece>\n"
        "  </StructuredGrid>\n"
        "</VTKFile>\n"
    )


def write_vts(path: Path, ds: Any, index: int, geo: Georef) -> list[Path]:
    """Write frame ``index`` as an XML structured grid (``.vts``)."""
    with atomic_file(path) as tmp:
        tmp.write_text(_vts_text(ds, index, geo), encoding="ascii")
    return [path]


def write_vtk(path: Path, ds: Any, index: int, geo: Georef) -> list[Path]:
    """Write frame ``index`` as a legacy binary structured grid (``.vtk``, big-endian)."""
    ny, nx = len(geo.y) - 1, len(geo.x) - 1
    count = (nx + 1) * (ny + 1)
    time = float(ds["time"].values[index])
    parts = [
        b"# vtk DataFile Version 3.0\n",
        f"grainflow frame {index} at t={time!r}\n".encode("ascii"),
        b"BINARY\nDATASET STRUCTURED_GRID\n",
        "FIELD FieldData 1\nTIME 1 1 double\n".encode("ascii"),
        np.array([time], dtype=">f8").tobytes(),
        f"\nDIMENSIONS {nx + 1} {ny + 1} 1\nPOINTS {count} double\n".encode("ascii"),
        np.ascontiguousarray(_points(geo), dtype=">f8").tobytes(),
        f"\nPOINT_DATA {count}\n".encode("ascii"),
    ]
    for name in _NAMES:
        parts.append(f"SCALARS {name} double 1\nLOOKUP_TABLE default\n".encode("ascii"))
        parts.append(np.ascontiguousarray(field_values(ds, index, name), dtype=">f8").tobytes())
        parts.append(b"\n")
    with atomic_file(path) as tmp:
        tmp.write_bytes(b"".join(parts))
    return [path]


def write_pvd(path: Path, ds: Any, geo: Georef) -> list[Path]:
    """Write every saved frame: ``NAME/NAME_0000.vts``, ... and the collection ``NAME.pvd``.

    The folder is built beside its place and moved there whole, then the collection is
    written: a reader never finds a collection naming a file that is not there.
    """
    folder = path.with_suffix("")
    stem = path.stem
    times = np.asarray(ds["time"].values, dtype=np.float64)
    digits = max(4, len(str(len(times) - 1)))
    names = [f"{stem}_{j:0{digits}d}.vts" for j in range(len(times))]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp", dir=path.parent))
    try:
        for j, name in enumerate(names):
            (tmp / name).write_text(_vts_text(ds, j, geo), encoding="ascii")
        os.chmod(tmp, 0o755)
        if folder.exists():
            if not folder.is_dir() or any(not p.name.startswith(f"{stem}_")
                                          for p in folder.iterdir()):
                raise FileExistsError(f"{folder} exists and is not a folder of {stem}_*.vts "
                                      "frames; not replacing it")
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    rows = "".join(f'    <DataSet timestep="{t!r}" part="0" file="{folder.name}/{name}"/>\n'
                   for t, name in zip(times.tolist(), names, strict=True))
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
            f"  <Collection>\n{rows}  </Collection>\n</VTKFile>\n")
    with atomic_file(path) as tmp_pvd:
        tmp_pvd.write_text(text, encoding="ascii")
    return [path, folder]
