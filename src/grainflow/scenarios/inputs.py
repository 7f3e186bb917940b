"""What a scenario's field keys describe, on the grid: expressions, files, masks, the source.

A field (``[initial] u``, ``[source] f``) is an expression in the grid's coordinates (and
``t`` for the source), evaluated by :mod:`grainflow.scenarios.expressions`, a number, or the
path of a ``.npy`` / ``.nc`` file or of a raster (``.tif``, ``.tiff``, ``.asc``, 2-D only); a
mask (``[grid] table``, ``walls``) is an expression in ``x, y``, a number or a ``.npy`` /
``.png`` / raster file. Files are read by :mod:`grainflow.readers` and
:mod:`grainflow.rasters`; a raster holds one value per node and its nodata cells are off the
table (:meth:`Rasters.off_table`).
From Python, a NumPy array of the grid's shape may stand for a field or a mask
(:meth:`grainflow.scenarios.Scenario.from_dict`); it is checked as a file's values are.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from grainflow import readers
from grainflow.errors import ScenarioError
from grainflow.grids import Grid, Grid2D
from grainflow.rasters import Raster, is_raster_path, read_raster
from grainflow.scenarios.admissible import check_finite_pour, check_nonnegative
from grainflow.scenarios.expressions import evaluate, names_in, program

__all__ = ["Rasters", "Source", "evaluate_field", "load_field", "looks_like_path", "read_mask"]


class Rasters:
    """The raster files a scenario names, each read once, and placed on its grid."""

    def __init__(self, base_dir: Path) -> None:
        self._base_dir = base_dir
        self._read: dict[Path, Raster] = {}

    def path(self, spec: Any) -> Path:
        """The file a raster key names (relative to the scenario's folder)."""
        path = Path(str(spec).strip())
        return path if path.is_absolute() else self._base_dir / path

    def get(self, spec: Any, where: str) -> Raster:
        """The raster ``spec`` names, read on first use."""
        path = self.path(spec)
        if path not in self._read:
            self._read[path] = read_raster(path, where)
        return self._read[path]

    def on_grid(self, spec: Any, grid: Grid, where: str) -> Raster:
        """The raster ``spec`` names, which must have one cell per node of ``grid`` and, on a
        grid placed by a raster, lie on its nodes."""
        if not isinstance(grid, Grid2D):
            raise ScenarioError(f"{where}: a raster is for 2-D tables: give length = [Lx, Ly] "
                                "and n = [nx, ny], or [grid] from")
        raster = self.get(spec, where)
        ny, nx = grid.shape
        if raster.shape != grid.shape:
            raise ScenarioError(
                f"{where}: {str(self.path(spec))!r} is a raster of {raster.describe()}, the grid "
                f"needs {nx} x {ny} (one cell a node: n + 1 along x and y)"
            )
        if grid.georeferenced and raster.cell is not None:
            h = grid.dx
            shift = max(abs(a - b) for a, b in zip(raster.origin, grid.origin, strict=True))
            if abs(raster.cell - h) > 1e-6 * h or shift > 1e-6 * h:
                x0, y0 = raster.origin
                raise ScenarioError(
                    f"{where}: {str(self.path(spec))!r} has cells of {raster.cell:.6g} from "
                    f"({x0:.10g}, {y0:.10g}), the grid's are of {h:.6g} from "
                    f"({grid.origin[0]:.10g}, {grid.origin[1]:.10g})"
                )
        return raster

    def off_table(self, specs: Mapping[str, Any], grid: Grid2D) -> np.ndarray | None:
        """The nodes where a raster among ``specs`` (``where -> value``) has no data, or
        ``None`` when none is a raster. A raster of another shape is left to the reading of
        its key, which says so."""
        off: np.ndarray | None = None
        for where, spec in specs.items():
            if not is_raster_path(spec):
                continue
            raster = self.get(spec, where)
            if raster.shape == grid.shape:
                off = ~raster.valid if off is None else off | ~raster.valid
        return off


class Source:
    """The source ``f(x, t) >= 0``, evaluated on the grid (once, unless it depends on ``t``)."""

    def __init__(self, spec: Any, grid: Grid, base_dir: Path, where: str,
                 rasters: Rasters | None = None) -> None:
        self._grid = grid
        self._where = where
        self._text: str | None = None
        self._fixed: np.ndarray | None = None
        if isinstance(spec, str) and not looks_like_path(spec):
            depends = names_in(spec, (*grid.dims, "t", "L"), where)
            if "t" in depends:
                self._text = spec
                self.at(0.0)  # validate at t = 0
                return
            self._fixed = evaluate_field(spec, grid, where, {"t": 0.0})
        else:
            self._fixed = load_field(spec, grid, base_dir, where, rasters)
        check_nonnegative(self._fixed, grid, where, "f")
        check_finite_pour(self._fixed, grid, where)
        self._fixed.flags.writeable = False

    @property
    def time_dependent(self) -> bool:
        """Whether ``f`` depends on ``t``."""
        return self._text is not None

    @property
    def is_zero(self) -> bool:
        """True for a source that is identically zero (no source)."""
        if not hasattr(self, "_zero"):
            self._zero = self._fixed is not None and not self._fixed.any()
        return self._zero

    def program(self) -> tuple[np.ndarray, ...] | None:
        """A source that depends on time as a program for the compiled loop:
        ``(prog, consts, xs, ys)`` (see :func:`grainflow.scenarios.expressions.program`), or
        ``None`` (a fixed source, or one the program cannot reproduce: it is evaluated with
        NumPy before every step)."""
        if self._text is None:
            return None
        two = isinstance(self._grid, Grid2D)
        compiled = program(self._text, ("x", "y") if two else ("x",),
                           {"L": float(self._grid.length)}, self._where)
        if compiled is None:
            return None
        xs = np.ascontiguousarray(self._grid.x, dtype=float)
        ys = (np.ascontiguousarray(self._grid.y, dtype=float) if two  # type: ignore[union-attr]
              else np.zeros(1))
        return (*compiled, xs, ys)

    def at(self, t: float) -> np.ndarray:
        """The source on the grid at time ``t``."""
        if self._fixed is not None:
            return self._fixed
        assert self._text is not None
        values = evaluate_field(self._text, self._grid, f"{self._where} at t={t:g}", {"t": t})
        check_nonnegative(values, self._grid, f"{self._where} at t={t:g}", "f")
        check_finite_pour(values, self._grid, f"{self._where} at t={t:g}")
        return values


def looks_like_path(spec: str) -> bool:
    return spec.strip().lower().endswith((".npy", ".nc")) or is_raster_path(spec)


def evaluate_field(text: str, grid: Grid, where: str, extra: Mapping[str, float]) -> np.ndarray:
    env: dict[str, Any] = dict(grid.mesh() if isinstance(grid, Grid2D) else grid.coords())
    env.update(extra)
    env.setdefault("L", grid.length)
    return evaluate(text, env, where, shape=grid.shape)


def _hint(grid: Grid) -> str:
    return "ny + 1 rows, nx + 1 columns" if isinstance(grid, Grid2D) else "n + 1 nodes"


def load_field(spec: Any, grid: Grid, base_dir: Path, where: str,
               rasters: Rasters | None = None) -> np.ndarray:
    if isinstance(spec, np.ndarray):
        return readers.check_array(spec, where, grid.shape, _hint(grid))
    if isinstance(spec, int | float):
        return np.full(grid.shape, float(spec))
    if is_raster_path(spec):  # nodata cells read as 0: they are off the table
        return (rasters or Rasters(base_dir)).on_grid(spec, grid, where).values.copy()
    path = Path(spec)
    if not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() == ".npy":
        return readers.load_npy(path, where, grid.shape)
    return readers.load_nc_field(path, where, where.rsplit(" ", 1)[-1], grid.shape)


def read_mask(spec: Any, grid: Grid2D, base_dir: Path, where: str,
              rasters: Rasters | None = None) -> np.ndarray:
    """A boolean mask from an expression in x, y, a number, a .npy file, a .png image, a
    raster or an array (true where it holds data other than 0)."""
    if isinstance(spec, np.ndarray):
        return readers.check_array(spec, where, grid.shape, _hint(grid)) != 0.0
    if isinstance(spec, int | float):
        return np.full(grid.shape, bool(spec))
    text = str(spec).strip()
    if is_raster_path(text):
        raster = (rasters or Rasters(base_dir)).on_grid(text, grid, where)
        return raster.valid & (raster.values != 0.0)
    if not text.lower().endswith((".npy", ".png")):
        env: dict[str, Any] = dict(grid.mesh())
        env["L"] = grid.length
        return evaluate(text, env, where, shape=grid.shape) != 0.0
    path = Path(text)
    if not path.is_absolute():
        path = base_dir / path
    if path.suffix.lower() == ".npy":
        hint = "ny + 1 rows, nx + 1 columns; a .png mask is resampled"
        return readers.load_npy(path, where, grid.shape, hint) != 0.0
    return readers.load_png_mask(path, where, grid.shape)
