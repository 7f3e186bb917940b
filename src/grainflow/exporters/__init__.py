"""Results out to the files other tools read: GeoTIFF, ASCII grid, STL, VTK, CSV.

:func:`export` writes one result (a dataset of :func:`grainflow.simulate`, or a file or store
it wrote) in the format its file name says:

===========  ===============================================================  ===========
suffix       what                                                             needs
===========  ===============================================================  ===========
``.tif``     GeoTIFF of one frame's field, north up, CRS and geotransform     ``rasterio``
``.asc``     ESRI ASCII grid of one frame's field (``.prj`` beside it: CRS)
``.stl``     the pile of one frame as a closed solid on the table             ``numpy-stl``
``.vts``     one frame as a VTK XML structured grid (``u``, ``v``, surface)
``.vtk``     one frame as a legacy VTK structured grid
``.pvd``     every saved frame: ``.vts`` files and a ParaView collection
``.csv``     the diagnostics on ``time``, one row per frame (``profile``:
             one frame node by node), units in the header
===========  ===============================================================  ===========

``rasterio`` and ``numpy-stl`` come with ``pip install 'grainflow[geo]'``. A 1-D result
exports ``.csv`` only. It reads results and never runs one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grainflow.errors import ExportError
from grainflow.exporters.frames import FIELD_NAMES, Frame, georef, pick_frame, units_of

__all__ = ["EXPORT_SUFFIXES", "FIELD_NAMES", "Exported", "export"]

#: The formats, by suffix, and what each holds.
EXPORT_SUFFIXES = {
    ".tif": "GeoTIFF of one frame", ".tiff": "GeoTIFF of one frame",
    ".asc": "ESRI ASCII grid of one frame", ".stl": "the pile of one frame as a solid",
    ".vts": "VTK structured grid of one frame", ".vtk": "legacy VTK grid of one frame",
    ".pvd": "every frame for ParaView", ".csv": "the diagnostics (or a profile)",
}


@dataclass(frozen=True)
class Exported:
    """What :func:`export` wrote: the files, the frame (``None`` for every frame) and notes."""

    paths: list[Path]
    frame: Frame | None = None
    notes: list[str] = field(default_factory=list)


def export(ds: Any, path: str | Path, *, time: float | None = None, field: str = "surface",
           dtype: str = "float32", profile: bool = False) -> Exported:
    """Write the result ``ds`` to ``path`` in the format of its suffix.

    Parameters
    ----------
    ds
        A result: the dataset of a run, or the path of a ``.nc`` file or ``.zarr`` store.
    path
        The file to write (see the module for the suffixes); replaced if it exists.
    time
        For the formats of one frame: the saved frame nearest this time (the last by
        default). :attr:`Exported.frame` says which was written.
    field
        ``"u"``, ``"v"`` or ``"surface"`` (``u + v``) for ``.tif``, ``.asc`` and ``.stl``.
    dtype
        ``"float32"`` or ``"float64"``: the values of a ``.tif`` or ``.asc``.
    profile
        For ``.csv``: one frame node by node instead of the diagnostics.

    Returns
    -------
    Exported
        The files written, the frame and notes (the STL's volume against the result's).

    Raises
    ------
    ExportError
        In one line: an unknown suffix or field, a 2-D format on a 1-D result, a library
        the format needs that is not installed.
    """
    if isinstance(ds, str | Path):
        from grainflow.io import open_result

        ds = open_result(ds)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EXPORT_SUFFIXES:
        listed = ", ".join(EXPORT_SUFFIXES)
        raise ExportError(f"{path}: cannot export to {suffix or 'a file without a suffix'}; "
                          f"give one of {listed}")
    if field not in FIELD_NAMES:
        raise ExportError(f"field {field!r}: give one of {', '.join(FIELD_NAMES)}")
    if "u" not in ds.variables or "time" not in ds.variables:
        raise ExportError("not the result of a run (no u, no time)")
    if suffix == ".csv":
        return _csv(ds, path, time, field, profile)
    geo = georef(ds, suffix)
    if suffix == ".pvd":
        from grainflow.exporters.vtk import write_pvd

        return Exported(write_pvd(path, ds, geo), None,
                        [f"{ds.sizes['time']} frames; open {path.name} in ParaView"])
    frame = pick_frame(ds, time, field)
    if suffix in (".tif", ".tiff"):
        from grainflow.exporters.rasters import write_geotiff

        return Exported(write_geotiff(path, frame, geo, units_of(ds, "u"), dtype), frame)
    if suffix == ".asc":
        from grainflow.exporters.rasters import write_ascii

        return Exported(write_ascii(path, frame, geo, dtype), frame)
    if suffix == ".stl":
        return _stl(ds, path, frame, geo)
    from grainflow.exporters.vtk import write_vtk, write_vts

    writer = write_vts if suffix == ".vts" else write_vtk
    return Exported(writer(path, ds, frame.index, geo), frame)


def _csv(ds: Any, path: Path, time: float | None, field: str, profile: bool) -> Exported:
    from grainflow.exporters.tables import write_diagnostics, write_profile

    if not profile:
        return Exported(write_diagnostics(path, ds), None,
                        [f"{ds.sizes['time']} frames of the diagnostics"])
    frame = pick_frame(ds, time, field)
    return Exported(write_profile(path, ds, frame), frame)


def _stl(ds: Any, path: Path, frame: Frame, geo: Any) -> Exported:
    from grainflow.exporters.mesh import write_stl

    paths, body = write_stl(path, frame, geo)
    notes = [f"a solid of {len(body.triangles)} triangles, volume {body.volume:.6g}"]
    if frame.field == "surface" and "volume" in ds.variables:
        notes[0] += f" (the result's volume: {float(ds['volume'].values[frame.index]):.6g})"
    if body.pinched_edges:
        notes.append(f"the solid pinches to no thickness along {body.pinched_edges} edges, "
                     "where two parts of the pile touch at height 0")
    return Exported(paths, frame, notes)
