"""What the continuum models (HK, modified, BCRE) share: their compiled kernels on a line and on
a plane, the SSP Runge-Kutta schemes, and one base class for the model classes.

A continuum model is given by its tendency ``(u_t, v_t)`` (a semi-discretised PDE); the one
compiled loop (:mod:`grainflow.kernels.loop`) advances it by an explicit strong-stability-
preserving Runge-Kutta scheme of :data:`SCHEMES` (Shu-Osher form), a convex combination of
forward Euler steps, so every property one Euler step keeps is kept by the whole step.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.grids import Grid, Grid1D
from grainflow.kernels import continuum1d, continuum2d, discrete2d, loop
from grainflow.models.base import GRADIENTS, Params, check_gradient

__all__ = [
    "GRADIENTS", "SCHEMES", "ContinuumBase", "Line", "Plane", "check_gradient", "require_1d",
]

#: Explicit SSP Runge-Kutta schemes in Shu-Osher form: stage k is
#: ``y_k = a * y_0 + b * (y_{k-1} + dt * L(y_{k-1}))`` for each ``(a, b)``.
SCHEMES: dict[str, tuple[tuple[float, float], ...]] = {
    "euler": ((0.0, 1.0),),
    "ssprk2": ((0.0, 1.0), (0.5, 0.5)),
}

def require_1d(grid: object, name: str) -> Grid1D:
    """The grid, if it is 1-D; a one-line :class:`ScenarioError` otherwise."""
    if getattr(grid, "ndim", 1) != 1:
        raise ScenarioError(f"[model] name = {name!r} is implemented on 1-D tables only")
    return grid  # type: ignore[return-value]


class Plane:
    """A 2-D continuum model's compiled kernels with what they need: node kinds, the table's
    edge fractions, per-row scratch, the way ``G`` is taken.

    ``gradient`` is ``"norm"`` (``|grad u|``, the largest directional derivative at kinks) or
    ``"axis"`` (the steepest axis slope, the counterpart of (8.4)); see
    :mod:`grainflow.kernels.gradient2d` and docs/2d.md. ``kernel`` is the model's tendency in
    :mod:`grainflow.kernels.continuum2d`; ``downhill`` chooses its transport rate (drops for
    HK's flux form, rises for the modified model).
    """

    def __init__(self, grid: Grid, gradient: str, kernel: Any, downhill: bool) -> None:
        check_gradient(gradient)
        self.dx = grid.dx
        self.kinds = np.ascontiguousarray(grid.kinds)  # type: ignore[union-attr]
        self.edges = np.ascontiguousarray(grid.edge_fractions)  # type: ignore[union-attr]
        self.reach = continuum2d.reach(self.kinds, self.edges)
        self.rows = np.zeros(self.kinds.shape[0])
        self.gradient = GRADIENTS[gradient]
        self.kernel, self.downhill = kernel, downhill

    def stable_step(self, p: Params, u: np.ndarray, v: np.ndarray) -> float:
        """``min(1/rate, dx/(gamma*max v))`` with the 2-D transport rate.

        See :func:`grainflow.kernels.continuum1d.step_bound`; ``max v`` is taken on the
        kernels' threads. ``G`` is never below the steepest axis drop, so ``dx/(gamma*max v)``
        keeps (8.4) (docs/2d.md).
        """
        rate = continuum2d.transport_rate(u, self.kinds, self.edges, self.reach, self.dx,
                                          p.alpha, p.gamma, p.beta, self.downhill)
        vmax = float(discrete2d.field_max(v, self.rows))
        return float(continuum1d.step_bound(rate, vmax, self.dx, p.gamma))

    def family(self, p: Params, scheme: str) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        shape = self.kinds.shape
        self.u_mid, self.v_mid = np.zeros(shape), np.zeros(shape)  # the stages between
        code = loop.HK_2D if self.downhill else loop.MODIFIED_2D
        return (code, (self.dx, p.alpha, p.beta, p.gamma, self.gradient),
                (self.kinds, self.edges, self.reach, self.rows, self.u_mid, self.v_mid,
                 _stages(scheme)))

    def tendency(self, p: Params, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray,
                 dv: np.ndarray) -> float:
        """The model's 2-D tendency kernel; returns the outflow rate."""
        return float(self.kernel(u, v, f, self.kinds, self.edges, self.reach, self.dx, p.alpha,
                                 p.beta, p.gamma, self.gradient, du, dv, self.rows))


def _stages(scheme: str) -> np.ndarray:
    """The ``(a, b)`` pairs of an SSP scheme (:data:`SCHEMES`), ``(k, 2)``."""
    return np.array(SCHEMES[scheme], dtype=float).reshape(-1, 2)


class Line:
    """A 1-D continuum model's compiled kernels: its code, ``coef`` and scratch.

    ``coef`` is the model's transport coefficient (``beta``, or the grain speed ``s`` of BCRE);
    see :mod:`grainflow.kernels.continuum1d`.
    """

    def __init__(self, grid: Grid1D, code: int, coef: float) -> None:
        self.grid, self.code, self.coef = grid, code, coef
        self.scratch = np.empty(grid.shape[0] + 1)  # the stable step's per-node rates

    def family(self, p: Params, scheme: str) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        code = {continuum1d.HK: loop.HK_1D, continuum1d.MODIFIED: loop.MODIFIED_1D,
                continuum1d.BCRE: loop.BCRE_1D}[self.code]
        shape = self.grid.shape
        return (code, (self.grid.dx, p.alpha, self.coef, p.gamma),
                (np.zeros(shape), np.zeros(shape), self.scratch, _stages(scheme)))

    def stable_step(self, p: Params, u: np.ndarray, v: np.ndarray) -> float:
        """:func:`grainflow.kernels.continuum1d.stable_step` of the model."""
        return float(continuum1d.stable_step(self.code, u, v, self.grid.dx, p.alpha, self.coef,
                                             p.gamma, self.scratch))

    def tendency(self, p: Params, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray,
                 dv: np.ndarray) -> float:
        """The model's kernel of :data:`grainflow.kernels.continuum1d.TENDENCY`."""
        return float(continuum1d.TENDENCY[self.code](u, v, f, self.grid.dx, p.alpha, self.coef,
                                                     p.gamma, du, dv))


class ContinuumBase:
    """The body every continuum model shares: its kernels on the grid, and the three methods of
    :class:`~grainflow.models.base.ContinuumModel` handed to them.

    A model class sets the class attributes of the contract, ``code`` (its kernel family in
    :mod:`grainflow.kernels.continuum1d`), ``coef`` (the :class:`Params` field of its transport
    coefficient) and, if it runs on 2-D tables, ``kernel_2d`` (its tendency in
    :mod:`grainflow.kernels.continuum2d`) and ``downhill`` (its transport rate takes drops,
    HK's flux form, or rises, the modified model's advection).
    """

    name: ClassVar[str]
    kind: ClassVar[str] = "continuum"
    summary: ClassVar[str]
    guarantees: ClassVar[frozenset[str]]
    conservative: ClassVar[bool]
    scheme: ClassVar[str] = "ssprk2"
    code: ClassVar[int]
    coef: ClassVar[str] = "beta"
    kernel_2d: ClassVar[Any] = None
    downhill: ClassVar[bool] = True

    def __init__(self, params: Params, grid: Grid, gradient: str | None = None) -> None:
        self.params = params
        kernel = type(self).kernel_2d
        if grid.ndim == 2 and kernel is not None:
            self.grid: Grid = grid
            self.kernels: Line | Plane = Plane(grid, gradient or params.gradient, kernel,
                                               self.downhill)
        else:
            self.grid = require_1d(grid, self.name)
            self.kernels = Line(self.grid, self.code, getattr(params, self.coef))

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest forward Euler step that keeps the model's guarantees (see its Notes)."""
        return self.kernels.stable_step(self.params, u, v)

    def loop_family(self) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        return self.kernels.family(self.params, self.scheme)

    def tendency(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray, dv: np.ndarray
    ) -> float:
        """Fill ``du``, ``dv`` with the model's ``u_t``, ``v_t``; return the outflow rate over the
        table's edges."""
        return self.kernels.tendency(self.params, u, v, f, du, dv)
