"""The Hadeler-Kuttler model (1.3)-(1.4): the two-layer sandpile system the paper argues with.

Notes
-----
The model, with a source ``f >= 0`` poured onto the rolling layer::

    v_t = beta*(v*u_x)_x - gamma*(alpha - |u_x|)*v + f        (1.3)
    u_t = gamma*(alpha - |u_x|)*v                              (1.4)

Scheme (method of lines, first order in space, second order in time):

* transport ``beta*(v*u_x)_x``: conservative finite volumes, upwind. The flux through the
  interface ``i+1/2`` is ``q = -beta*(u_{i+1} - u_i)/dx * v_up``, ``v_up`` taken on the higher
  side, so matter moves downhill at the speed ``beta*|u_x|``;
* exchange ``gamma*(alpha - |u_x|)*v``: ``|u_x|`` by the upwind (Godunov / Rouy-Tourin)
  approximation of the eikonal term, ``max(u_i - u_{i-1}, u_i - u_{i+1}, 0)/dx``;
* time: the explicit two-stage strong-stability-preserving Runge-Kutta scheme (SSPRK2, Heun
  in Shu-Osher form, :data:`grainflow.stepping.SCHEMES`), a convex combination of forward
  Euler steps, so every property one Euler step keeps is kept by the whole step.

The approach follows the explicit finite-difference scheme of M. Falcone and S. Finzi Vita,
*A finite-difference approximation of a two-layer system for growing sandpiles*, SIAM J. Sci.
Comput. 28 (2006) 1120-1132 (an upwind discretisation of the eikonal equation for ``u``
coupled to an upwind one for the advection of ``v``, explicit under a CFL condition), with the
strong-stability-preserving time stepping of Gottlieb, Shu and Tadmor (SIAM Review 43 (2001)
89-112); the formulas above are the ones implemented (docs/continuum.md).

Stability (each Euler stage): ``dt <= 1/max_i(beta*(sum of drops at i)/dx^2 +
gamma*(alpha - |u_x|_i))`` keeps ``v >= 0``, and ``dt <= dx/(gamma*max v)`` keeps
``|u_x| <= alpha`` and ``u`` non-decreasing. Hence :attr:`HadelerKuttler.guarantees` holds
``slope``, ``nonnegative`` and ``monotone_u`` — *not* ``max_height``: HK has geysers (2.3).

Edges: the edge nodes hold ``u = v = 0``; the flux into them leaves the table (outflow
boundary for the rolling layer) and nothing enters from them. Because the transport is in flux
form and the exchange moves matter between the layers of one node, the mass ledger
``mass(t) - mass(0) - inflow(t) + outflow(t)`` is zero to round-off.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.grids import Grid, Grid1D
from grainflow.kernels import continuum1d, continuum2d, discrete2d, gradient2d, loop
from grainflow.kernels.continuum1d import HK
from grainflow.models.base import Params

__all__ = [
    "GRADIENTS",
    "HadelerKuttler",
    "Line",
    "Plane",
    "check_gradient",
    "reference_exchange",
    "reference_tendency",
]

#: How the 2-D exchange takes ``G`` (:mod:`grainflow.kernels.gradient2d`), by option name.
GRADIENTS = {"norm": gradient2d.NORM, "axis": gradient2d.AXIS}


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
        self.du, self.dv = np.zeros(shape), np.zeros(shape)
        code = loop.HK_2D if self.downhill else loop.MODIFIED_2D
        return (code, (self.dx, p.alpha, p.beta, p.gamma, self.gradient),
                (self.kinds, self.edges, self.reach, self.rows, self.du, self.dv,
                 _stages(scheme)))

    def tendency(self, p: Params, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray,
                 dv: np.ndarray) -> float:
        """The model's 2-D tendency kernel; returns the outflow rate."""
        return float(self.kernel(u, v, f, self.kinds, self.edges, self.reach, self.dx, p.alpha,
                                 p.beta, p.gamma, self.gradient, du, dv, self.rows))


def _stages(scheme: str) -> np.ndarray:
    """The ``(a, b)`` pairs of an SSP scheme (:data:`grainflow.stepping.SCHEMES`), ``(k, 2)``."""
    from grainflow.stepping import SCHEMES

    return np.array(SCHEMES[scheme], dtype=float).reshape(-1, 2)


def check_gradient(gradient: str) -> None:
    """A one-line :class:`ScenarioError` unless ``gradient`` names a way to take ``G``."""
    if gradient == "max":
        raise ScenarioError(
            "[model] gradient = 'max' is now 'axis' (the steepest slope along the axes, the "
            "continuum counterpart of (8.4)); the maximum over all directions is part of 'norm'"
        )
    if gradient not in GRADIENTS:
        raise ScenarioError(
            f"[model] gradient must be one of {', '.join(GRADIENTS)}, got {gradient!r}"
        )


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


class HadelerKuttler:
    """Hadeler-Kuttler model (1.3)-(1.4), finite-volume upwind, SSPRK2 (see the module Notes).

    On a 2-D table: ``v_t = beta*div(v*grad u) - gamma*(alpha - G)*v + f``, in flux form over
    the four faces of each node (:func:`grainflow.kernels.continuum2d.hk_tendency`), ``G`` the
    slope of :mod:`grainflow.kernels.gradient2d` (``[model] gradient``), slopes toward a sink
    taken to the table's edge.
    """

    name: ClassVar[str] = "hk"
    kind: ClassVar[str] = "continuum"
    summary: ClassVar[str] = "Hadeler-Kuttler PDE (1.3)-(1.4), finite-volume upwind, SSPRK2"
    guarantees: ClassVar[frozenset[str]] = frozenset({"slope", "nonnegative", "monotone_u"})
    conservative: ClassVar[bool] = True
    scheme: ClassVar[str] = "ssprk2"

    def __init__(self, params: Params, grid: Grid, gradient: str | None = None) -> None:
        self.params, self.grid = params, grid
        self.kernels: Line | Plane = (
            Plane(grid, gradient or params.gradient, continuum2d.hk_tendency, True)
            if grid.ndim == 2 else Line(require_1d(grid, self.name), HK, params.beta)
        )

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest forward Euler step keeping ``v >= 0`` and ``|u_x| <= alpha``."""
        return self.kernels.stable_step(self.params, u, v)

    def loop_family(self) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        return self.kernels.family(self.params, self.scheme)

    def tendency(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray, dv: np.ndarray
    ) -> float:
        """Fill ``du``, ``dv`` with (1.4), (1.3); return the outflow rate over the edges."""
        return self.kernels.tendency(self.params, u, v, f, du, dv)


# --- NumPy references: the executable specification the compiled kernels are tested against ---


def reference_exchange(u: np.ndarray, v: np.ndarray, dx: float, p: Params) -> np.ndarray:
    """``gamma*(alpha - |u_x|)*v`` with the upwind ``|u_x|``; zero at the edge nodes."""
    du = np.zeros_like(u)
    slope = np.maximum(np.maximum(u[1:-1] - u[:-2], u[1:-1] - u[2:]), 0.0) / dx
    du[1:-1] = p.gamma * (p.alpha - slope) * v[1:-1]
    return du


def reference_tendency(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """(1.3)-(1.4) semi-discretised in NumPy; returns ``(du, dv, outflow_rate)``."""
    du = reference_exchange(u, v, dx, p)
    g = np.diff(u) / dx  # slope on each interface i+1/2, i = 0..n-1
    v_up = np.where(g > 0, v[1:], v[:-1])
    q = -p.beta * g * v_up
    dv = np.zeros_like(v)
    dv[1:-1] = -(q[1:] - q[:-1]) / dx - du[1:-1] + f[1:-1]
    return du, dv, float(q[-1] - q[0])

