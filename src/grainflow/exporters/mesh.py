"""One frame of a 2-D result as a closed solid: a binary STL (``numpy-stl``).

The solid lies between the table (``z = 0``) and the field's surface ``z = h(x, y)``, the
piecewise-linear interpolant of the nodes on the triangles that split every cell along its
diagonal from ``(x_i, y_k)`` to ``(x_{i+1}, y_{k+1})``. Only the triangles with a vertex
above the table belong to it; every node of height 0 is a vertex of both the top and the
bottom, so the two meet along the rim of the pile and the solid is closed. Its volume is

.. math:: V = \\sum_T \\frac{|T|}{3} (h_1 + h_2 + h_3) = dx^2 \\sum_{k,i} h_{k,i},

the result's ``volume`` diagnostic (the integral of ``u + v``, Section 8) for the surface
``u + v``, since the outer nodes hold nothing. STL holds 32-bit floats, so the coordinates are
the table's own, from node ``(0, 0)`` (its place is in the file's header), and a height below
:data:`FLAT` times the solid's size (the larger of the table's side and the highest node)
is taken as 0: 32-bit coordinates cannot tell it from the table, and mesh readers merge such
vertices with the bottom's. The volume of the solid is computed with those heights at 0.

Where two parts of the pile touch along a line of nodes of height 0 (sand on both sides of a
wall one node thick, say), the solid pinches to nothing along that line: four triangles meet
at each edge there. :func:`write_stl` counts those edges.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grainflow.errors import ExportError
from grainflow.exporters.frames import Frame, Georef
from grainflow.exporters.rasters import GEO_HINT
from grainflow.io import atomic_file

__all__ = ["FLAT", "Solid", "solid", "write_stl"]

#: Heights below this fraction of the solid's size are 0 (the resolution of 32-bit floats).
FLAT = 1e-6


@dataclass(frozen=True)
class Solid:
    """The triangles of a solid, its volume and the edges where it pinches."""

    triangles: np.ndarray  # (count, 3, 3): the corners of each face, counter-clockwise outside
    volume: float
    pinched_edges: int


def _cell_triangles(shape: tuple[int, int]) -> np.ndarray:
    """The node indices (flat) of the two triangles of every cell, counter-clockwise from
    above: ``(count, 3)``."""
    rows, cols = shape
    k, i = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (k * cols + i).ravel()
    b, c, d = a + 1, a + cols + 1, a + cols  # (k, i+1), (k+1, i+1), (k+1, i)
    return np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])


def solid(frame: Frame, geo: Georef) -> Solid:
    """The closed solid between the table and the surface of ``frame`` (see the module).

    Notes
    -----
    The volume is :math:`\\sum_T |T| (h_1 + h_2 + h_3)/3`, which is :math:`dx^2 \\sum h` on
    this triangulation when the outer nodes hold nothing (Section 8's ``volume``).
    """
    h = np.asarray(frame.values, dtype=np.float64)
    if not np.isfinite(h).all() or (h < 0).any():
        raise ExportError(f"{frame.describe()}: a solid needs finite heights >= 0")
    rows, cols = h.shape
    size = max(float(geo.x[-1] - geo.x[0]), float(geo.y[-1] - geo.y[0]), float(h.max()))
    flat = np.where(h < FLAT * size, 0.0, h).ravel()
    tri = _cell_triangles((rows, cols))
    tri = tri[(flat[tri] > 0).any(axis=1)]
    yy, xx = np.meshgrid(geo.y - geo.y[0], geo.x - geo.x[0], indexing="ij")
    xy = np.stack([xx.ravel(), yy.ravel()], axis=1)
    top = np.concatenate([xy[tri], flat[tri][..., None]], axis=2)
    bottom = np.concatenate([xy[tri[:, ::-1]], np.zeros((len(tri), 3, 1))], axis=2)
    volume = float((0.5 * geo.dx * geo.dx / 3.0) * flat[tri].sum())
    return Solid(np.concatenate([top, bottom]), volume, _pinched(tri, flat))


def _pinched(tri: np.ndarray, flat: np.ndarray) -> int:
    """Edges of nodes of height 0 shared by two triangles of the solid."""
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = edges[(flat[edges] == 0).all(axis=1)]
    if not len(edges):
        return 0
    _, counts = np.unique(np.sort(edges, axis=1), axis=0, return_counts=True)
    return int((counts > 1).sum())


def write_stl(path: Path, frame: Frame, geo: Georef) -> tuple[list[Path], Solid]:
    """Write the solid of ``frame`` as a binary STL; return the files written and the solid."""
    try:
        from stl import Mode, mesh
    except ImportError:
        raise ExportError(f"writing an STL needs numpy-stl: {GEO_HINT}") from None
    body = solid(frame, geo)
    if not len(body.triangles):
        raise ExportError(f"{frame.describe()} is 0 everywhere: there is no solid to write")
    out = mesh.Mesh(np.zeros(len(body.triangles), dtype=mesh.Mesh.dtype),
                    name=f"grainflow x0={geo.x[0]:.10g} y0={geo.y[0]:.10g}")
    out.vectors[:] = body.triangles
    with atomic_file(path, suffix=".stl") as tmp:
        out.save(str(tmp), mode=Mode.BINARY)
    return [path], body
