"""Geometry of the table: node coordinates, spacing and masks.

A 1-D table ``[0, length]`` is split into ``n`` equal intervals with nodes ``x_0 .. x_n``; the
two end nodes are the table's edges, where ``u = v = 0`` (4.3) and where rolling matter leaves.
A 2-D table (Section 8) is a rectangle of square cells whose nodes are on the table, off it
(sinks, outflow) or walls (they hold matter back); see :class:`Grid2D`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.kernels.constants import ACTIVE, SINK, WALL

__all__ = ["ACTIVE", "SINK", "WALL", "Grid", "Grid1D", "Grid2D"]


@dataclass(frozen=True)
class Grid1D:
    """A uniform 1-D mesh of ``n`` intervals on ``[0, length]``.

    Parameters
    ----------
    length
        Length of the table, ``> 0``.
    n
        Number of intervals, ``>= 2``.
    """

    length: float
    n: int

    ndim = 1
    dims = ("x",)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.length) and self.length > 0):
            raise ScenarioError(f"[grid] length must be a positive number, got {self.length}")
        if int(self.n) != self.n or self.n < 2:
            raise ScenarioError(f"[grid] n must be an integer >= 2, got {self.n}")

    @property
    def dx(self) -> float:
        """Node spacing ``length / n``."""
        return self.length / self.n

    @property
    def shape(self) -> tuple[int]:
        """Shape of a field on the nodes, ``(n + 1,)``."""
        return (self.n + 1,)

    @cached_property
    def x(self) -> np.ndarray:
        """Node coordinates ``x_i = i*dx``."""
        return np.linspace(0.0, self.length, self.n + 1)

    def coords(self) -> dict[str, np.ndarray]:
        """Coordinates by dimension name, for expressions and output."""
        return {"x": self.x}

    @property
    def cell_measure(self) -> float:
        """Length (1-D) that one node stands for in integrals."""
        return self.dx

    def integrate(self, a: np.ndarray) -> float:
        """Trapezoidal integral of a nodal field (the piecewise-linear interpolant's integral)."""
        return float(self.dx * (a.sum() - 0.5 * (a[0] + a[-1])))

    def interior_sum(self, a: np.ndarray) -> float:
        """Sum of a nodal field over the interior nodes (the edge nodes hold no matter)."""
        return float(a[1:-1].sum())

    def describe_node(self, index: int | tuple[int, ...]) -> str:
        """Human-readable location of a node for messages."""
        i = int(np.ravel(index)[0])
        return f"x={self.x[i]:.6g} (node {i})"


@dataclass(frozen=True)
class Grid2D:
    """A uniform 2-D mesh of square cells on ``[0, lx] x [0, ly]``, with a table and walls.

    Nodes are ``(x_i, y_k) = (i*dx, k*dx)``, ``i = 0..nx``, ``k = 0..ny``; arrays are indexed
    ``[k, i]`` (dims ``("y", "x")``). Every node is one of three kinds (:attr:`kinds`):

    ``ACTIVE``
        On the table: holds matter, takes part in the model (8.1)-(8.2).
    ``SINK``
        Off the table, or on the outer border (8.3): holds ``u = v = 0``; what reaches it has
        left the table (outflow).
    ``WALL``
        Holds matter back: holds ``u = v = 0``, receives nothing, is never a lower neighbour,
        and the direction toward it is ignored when slopes are taken.

    Parameters
    ----------
    lx, ly
        Side lengths, ``> 0``.
    nx, ny
        Numbers of intervals, ``>= 2``; the cells must be square (``lx/nx == ly/ny``).
    table
        Boolean mask of shape ``(ny+1, nx+1)``, true on the table; ``None`` for the whole
        rectangle. The outer border is never on the table.
    walls
        Boolean mask of the wall nodes, or ``None`` for no walls.
    edges
        Where the table ends between a node on it and a sink: ``edges[d, k, i]`` in
        ``(0, 1]`` is the fraction of the link from node ``(k, i)`` toward direction ``d`` of
        :data:`grainflow.kernels.gradient2d.DIRECTIONS` at which the edge lies, shape
        ``(8, ny+1, nx+1)``; ``None`` puts the edge at the sink nodes (every fraction 1). Only
        the continuum models read it (:attr:`edge_fractions`).
    origin
        Coordinates ``(x_0, y_0)`` of node ``(0, 0)``; ``(0, 0)`` unless the grid is taken
        from a raster (``[grid] from``), whose lower-left cell centre it then is.
    crs
        The coordinate reference system of a grid taken from a raster, as WKT, or ``None``.
    """

    lx: float
    ly: float
    nx: int
    ny: int
    table: np.ndarray | None = field(default=None, compare=False, repr=False)
    walls: np.ndarray | None = field(default=None, compare=False, repr=False)
    edges: np.ndarray | None = field(default=None, compare=False, repr=False)
    origin: tuple[float, float] = (0.0, 0.0)
    crs: str | None = field(default=None, repr=False)

    ndim = 2
    dims = ("y", "x")

    def __post_init__(self) -> None:
        for name in ("lx", "ly"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ScenarioError(f"[grid] length must hold positive numbers, got {value}")
        for name in ("nx", "ny"):
            value = getattr(self, name)
            if int(value) != value or value < 2:
                raise ScenarioError(f"[grid] n must hold integers >= 2, got {value}")
        hx, hy = self.lx / self.nx, self.ly / self.ny
        if abs(hx - hy) > 1e-9 * max(hx, hy):
            raise ScenarioError(
                f"[grid] cells must be square: length/n gives dx={hx:.6g} along x and "
                f"dy={hy:.6g} along y (choose n proportional to length)"
            )
        for name in ("table", "walls"):
            mask = getattr(self, name)
            if mask is not None and np.shape(mask) != self.shape:
                raise ScenarioError(
                    f"[grid] {name} mask has shape {np.shape(mask)}, the grid needs {self.shape}"
                )
        if not all(np.isfinite(c) for c in self.origin):
            raise ScenarioError(f"[grid] origin must be finite, got {self.origin}")
        if self.edges is not None:
            e = np.asarray(self.edges)
            if e.shape != (8, *self.shape) or not ((e > 0) & (e <= 1)).all():
                raise ScenarioError(f"[grid] edge fractions must have shape {(8, *self.shape)} "
                                    "and lie in (0, 1]")

    @property
    def length(self) -> float:
        """The longer side, ``max(lx, ly)``: the table's length scale."""
        return float(max(self.lx, self.ly))

    @property
    def lengths(self) -> tuple[float, float]:
        """Side lengths ``(lx, ly)``."""
        return (float(self.lx), float(self.ly))

    @property
    def n(self) -> tuple[int, int]:
        """Numbers of intervals ``(nx, ny)``."""
        return (int(self.nx), int(self.ny))

    @property
    def dx(self) -> float:
        """Side of a square cell, ``lx / nx == ly / ny``."""
        return self.lx / self.nx

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of a field on the nodes, ``(ny + 1, nx + 1)``."""
        return (self.ny + 1, self.nx + 1)

    @cached_property
    def x(self) -> np.ndarray:
        """Node coordinates along x, ``x_i = x_0 + i*dx``."""
        return self.origin[0] + np.linspace(0.0, self.lx, self.nx + 1)

    @cached_property
    def y(self) -> np.ndarray:
        """Node coordinates along y, ``y_k = y_0 + k*dx``."""
        return self.origin[1] + np.linspace(0.0, self.ly, self.ny + 1)

    @property
    def georeferenced(self) -> bool:
        """Whether the grid was placed by a raster (it has an origin or a CRS)."""
        return self.crs is not None or self.origin != (0.0, 0.0)

    @property
    def geotransform(self) -> tuple[float, float, float, float, float, float]:
        """The GDAL geotransform of the nodes as stored (rows of increasing ``y``): the nodes
        are the centres of cells of side ``dx``, ``(x_0 - dx/2, dx, 0, y_0 - dx/2, 0, dx)``."""
        h = self.dx
        return (self.origin[0] - h / 2, h, 0.0, self.origin[1] - h / 2, 0.0, h)

    def spatial_ref(self) -> dict[str, str] | None:
        """The attributes of a result's ``spatial_ref`` variable, as rioxarray writes them
        (``crs_wkt`` and ``spatial_ref``: the CRS as WKT, where known; ``GeoTransform``), or
        ``None`` for a grid no raster placed."""
        if not self.georeferenced:
            return None
        attrs = {"GeoTransform": " ".join(repr(float(v)) for v in self.geotransform)}
        if self.crs is not None:
            attrs.update(crs_wkt=self.crs, spatial_ref=self.crs)
        return attrs

    def coords(self) -> dict[str, np.ndarray]:
        """1-D coordinate arrays by dimension name, for output."""
        return {"y": self.y, "x": self.x}

    def mesh(self) -> dict[str, np.ndarray]:
        """2-D coordinate arrays ``x[k, i]``, ``y[k, i]`` (read-only), for expressions."""
        return dict(self._mesh)

    @cached_property
    def _mesh(self) -> dict[str, np.ndarray]:
        yy, xx = np.meshgrid(self.y, self.x, indexing="ij")
        xx.flags.writeable = False
        yy.flags.writeable = False
        return {"x": xx, "y": yy}

    @cached_property
    def kinds(self) -> np.ndarray:
        """Kind of every node (:data:`SINK`, :data:`ACTIVE`, :data:`WALL`), ``int8``."""
        kinds = np.full(self.shape, ACTIVE, dtype=np.int8)
        if self.table is not None:
            kinds[~np.asarray(self.table, bool)] = SINK
        kinds[0, :] = kinds[-1, :] = SINK
        kinds[:, 0] = kinds[:, -1] = SINK
        if self.walls is not None:
            kinds[np.asarray(self.walls, bool)] = WALL
        kinds.flags.writeable = False
        return kinds

    @cached_property
    def edge_fractions(self) -> np.ndarray:
        """:attr:`edges`, or ones (the edge at the sink nodes); ``float64``, read-only."""
        if self.edges is None:
            out = np.ones((8, *self.shape))
        else:
            out = np.array(self.edges, dtype=np.float64)
        out.flags.writeable = False
        return out

    @cached_property
    def active(self) -> np.ndarray:
        """Boolean mask of the nodes on the table (neither sink nor wall)."""
        out = self.kinds == ACTIVE
        out.flags.writeable = False
        return out

    @cached_property
    def wall_mask(self) -> np.ndarray:
        """Boolean mask of the wall nodes."""
        out = self.kinds == WALL
        out.flags.writeable = False
        return out

    @property
    def cell_measure(self) -> float:
        """Area ``dx**2`` that one node stands for in integrals."""
        return self.dx * self.dx

    def integrate(self, a: np.ndarray) -> float:
        """Integral of a nodal field: ``dx**2`` times its sum over the table's nodes.

        Sinks and walls hold nothing, so this equals the trapezoidal rule on the rectangle
        for every field that vanishes off the table.
        """
        return self.cell_measure * self.interior_sum(a)

    def interior_sum(self, a: np.ndarray) -> float:
        """Sum of a nodal field over the table's nodes (sinks and walls hold no matter).

        Compiled and serial: called on every step (the inflow of the source), it allocates
        nothing and gives the same sum for any thread count.
        """
        from grainflow.kernels.discrete2d import table_sum

        return float(table_sum(np.ascontiguousarray(a, dtype=np.float64), self.kinds))

    def describe_node(self, index: int | tuple[int, ...]) -> str:
        """Location of a node for messages; ``index`` is ``(k, i)`` or a flat index."""
        flat = np.ravel(index)
        if flat.size == 1:
            kk, ii = np.unravel_index(int(flat[0]), self.shape)
            k, i = int(kk), int(ii)
        else:
            k, i = int(flat[0]), int(flat[1])
        return f"x={self.x[i]:.6g}, y={self.y[k]:.6g} (cell {k}, {i})"


#: Either mesh.
Grid = Grid1D | Grid2D
