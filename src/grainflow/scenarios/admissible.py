"""The paper's conditions on initial data, checked before a run starts.

A standing layer and a rolling layer given as initial data must be admissible:

* (4.3): ``u >= 0`` and ``v >= 0`` everywhere and ``u = v = 0`` at the table's edges
  (:func:`check_nonnegative`, :func:`check_edges`);
* (8.3): on a 2-D table, nothing on the border, off the table or on a wall
  (:func:`check_off_table`);
* (4.4): ``|u_{i+1} - u_i| / dx <= alpha`` between neighbours (:func:`check_slopes`);
* (8.4): on a 2-D table, every axis-direction slope at most ``alpha``, the direction toward a
  wall excepted (:func:`check_slopes_2d`).

A slope within :data:`~grainflow.kernels.constants.TIE_RTOL` of ``alpha`` counts as
critical. Every violation is a :class:`~grainflow.errors.ScenarioError` naming the node.
"""

from __future__ import annotations

import math

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.grids import ACTIVE, WALL, Grid, Grid2D
from grainflow.kernels.constants import TIE_RTOL

__all__ = [
    "check_edges", "check_finite_pour", "check_nonnegative", "check_off_table", "check_slopes",
    "check_slopes_2d", "check_total",
]


def check_nonnegative(values: np.ndarray, grid: Grid, where: str, name: str) -> None:
    """(4.3): a layer must be finite and nonnegative at every node."""
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ScenarioError(f"{where}: {name} is not finite at {grid.describe_node(i)}")
    if (values < 0).any():
        i = int(np.argmin(values))
        raise ScenarioError(
            f"{where}: {name} is negative at {grid.describe_node(i)}: {values.flat[i]:.6g} (4.3)"
        )


def check_edges(values: np.ndarray, grid: Grid, where: str, name: str) -> None:
    """(4.3) in 1-D: a layer is 0 at both edges of the table; (8.3) on a 2-D table."""
    if isinstance(grid, Grid2D):
        check_off_table(values, grid, where, name)
        return
    for i in (0, grid.n):
        if values[i] != 0.0:
            raise ScenarioError(
                f"{where}: {name} must be 0 at the table's edge {grid.describe_node(i)} (4.3), "
                f"got {values[i]:.6g}"
            )


def check_off_table(values: np.ndarray, grid: Grid2D, where: str, name: str) -> None:
    """(8.3) on a 2-D table: nothing on the border, off the table, or on a wall."""
    kinds = grid.kinds
    bad = (kinds != ACTIVE) & (values != 0.0)
    if bad.any():
        k, i = (int(j) for j in np.argwhere(bad)[0])
        border = k in (0, grid.ny) or i in (0, grid.nx)
        what = (
            "on a wall" if kinds[k, i] == WALL
            else "on the table's edge" if border
            else "off the table"
        )
        raise ScenarioError(
            f"{where}: {name} must be 0 {what} (8.3), got {values[k, i]:.6g} at "
            f"{grid.describe_node((k, i))}"
        )


def check_slopes_2d(u: np.ndarray, grid: Grid2D, alpha: float, where: str) -> None:
    """(8.4): every axis-direction slope at most alpha (the direction toward a wall is not a
    slope)."""
    walls = grid.kinds == WALL
    worst: tuple[float, int, int, str] | None = None
    for axis, name in ((1, "x"), (0, "y")):
        with np.errstate(under="ignore"):
            slopes = np.abs(np.diff(u, axis=axis)) / grid.dx
        pair_wall = walls[:, 1:] | walls[:, :-1] if axis == 1 else walls[1:, :] | walls[:-1, :]
        slopes[pair_wall] = 0.0
        kk, ii = np.unravel_index(int(np.argmax(slopes)), slopes.shape)
        if worst is None or slopes[kk, ii] > worst[0]:
            worst = (float(slopes[kk, ii]), int(kk), int(ii), name)
    assert worst is not None
    slope, k, i = worst[:3]
    if slope > alpha * (1 + TIE_RTOL):
        k2, i2 = (k, i + 1) if worst[3] == "x" else (k + 1, i)
        raise ScenarioError(
            f"{where}: u breaks the critical slope (8.4) along {worst[3]} between "
            f"{grid.describe_node((k, i))} and {grid.describe_node((k2, i2))}: slope "
            f"{slope:.6g} > alpha={alpha:g}"
        )


def check_slopes(u: np.ndarray, grid: Grid, alpha: float, where: str) -> None:
    """(4.4) in 1-D: ``|u_{i+1} - u_i| / dx <= alpha``; (8.4) on a 2-D table."""
    if isinstance(grid, Grid2D):
        check_slopes_2d(u, grid, alpha, where)
        return
    with np.errstate(under="ignore"):
        slopes = np.abs(np.diff(u)) / grid.dx
    i = int(np.argmax(slopes))
    if slopes[i] > alpha * (1 + TIE_RTOL):
        raise ScenarioError(
            f"{where}: u breaks the critical slope (4.4) between x={grid.x[i]:.6g} and "
            f"x={grid.x[i + 1]:.6g} (nodes {i}, {i + 1}): slope {slopes[i]:.6g} > alpha={alpha:g}"
        )


def check_finite_pour(values: np.ndarray, grid: Grid, where: str) -> None:
    """The matter a source pours per unit time must be a finite number (its sum over the
    table's nodes can overflow where every value is finite)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.sum(values)) * grid.cell_measure
    if not math.isfinite(total):
        raise ScenarioError(
            f"{where}: f pours more matter per unit time than a float can hold "
            f"(its integral over the table overflows; largest value {float(values.max()):.6g})"
        )


def check_total(u: np.ndarray, v: np.ndarray, grid: Grid, where: str) -> None:
    """The matter of the initial layers must be a finite number (the sum over the table's nodes
    can overflow where every value is finite)."""
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.sum(u) + np.sum(v)) * grid.cell_measure
    if not math.isfinite(total):
        raise ScenarioError(
            f"{where}: u + v hold more matter than a float can hold "
            f"(their integral over the table overflows; largest v {float(v.max()):.6g})"
        )
