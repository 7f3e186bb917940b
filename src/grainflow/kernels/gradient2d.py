"""The slope ``G`` of the 2-D continuum models' exchange ``gamma*(alpha - G)*v``, compiled.

Two ways to take it (``[model] gradient``, :data:`NORM`, :data:`AXIS`):

``NORM`` (the default): ``G = |grad u|`` (8.6), and where ``u`` has a kink (a ridge, the apex
of a cone) the largest directional derivative ``max_s |D_s u|`` that the paper puts in place of
``|grad u|`` at such points (end of Section 8). Both are read as the steepest *downward*
directional derivative of a local reconstruction of ``u`` around the node:

* along each of the eight mesh directions ``d`` (four axes, spacing ``dx``; four diagonals,
  spacing ``sqrt(2)*dx``) the one-sided downward slope
  ``s_d = (u - u_d)/h_d + L(u - 2*u_d + u_2d, u_-d - 2*u + u_d)/(2*h_d)``: the upwind difference
  with the second-order correction of a limited one-sided derivative. ``L(a, b)`` is van Leer's
  harmonic mean ``2*a*b/(a + b)`` of the two second differences where they have the same sign
  and 0 where they do not (a kink); it is a smooth function of both, so the error of ``s_d``
  does not switch from one side of a grid axis to the other, as the upwind choice of the
  first-order difference, and a minmod choice of the smaller second difference, do. The
  correction is left out where the stencil leaves the table;
* in each of the eight octants between an axis direction ``a`` and a diagonal ``g`` the plane
  through the node with the downward slopes ``s_a``, ``s_g``: its steepest descent within the
  octant is ``sqrt(p**2 + q**2)`` with ``p = s_a``, ``q = sqrt(2)*s_g - s_a`` when that
  direction lies inside the octant (``0 <= q <= p``), otherwise the larger edge value
  ``max(s_a, s_g)``;
* ``G`` is the largest of these over the eight octants, and never less than the steepest
  first-order axis drop ``max_a (u - u_a)/dx``.

For a smooth ``u`` every octant's plane is the tangent plane to second order, so ``G =
|grad u| + O(dx**2)``, with an error that does not switch with the upwind side; on a ridge
along an axis or a diagonal, and on a face of a cone, ``G`` is the slope of the steeper face
(exactly ``alpha`` on the stationary pyramid's diagonal ridges, where the Rouy-Tourin norm
``sqrt(gx**2 + gy**2)`` of the first-order axis drops reads ``sqrt(2)*alpha``). The last bound
is what keeps (8.4): one forward Euler stage with ``dt*gamma*max v <= dx`` cannot lift a node
more than ``alpha*dx`` above a neighbour (docs/2d.md).

``AXIS``: ``G = max(gx, gy)``, the steepest first-order drop along the axes, the slope (8.4)
bounds and (8.1) deposits with: the continuum counterpart of the axis bound. Its stationary
pile on a round table is the diamond of the four-direction discrete model, not a cone.

**The table's edge.** Toward a sink (off the table) the slope is taken to where the edge is:
``u/(theta*h_d)``, with ``theta`` in ``(0, 1]`` the fraction of the link from the node to the
sink at which the table ends (``edges[d, k, i]``, :attr:`grainflow.grids.Grid2D.edges`; 1 when
the edge is at the sink node). With the edge at the sink nodes a round table's staircase of
sinks stands between 0 and ``dx`` outside the circle, by an amount that changes along the rim,
and the standing layer carries that ``O(dx)`` offset in along every ray: a pattern of valleys
the rolling layer collects into. Toward a wall there is no slope (the direction is ignored).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from grainflow.kernels.constants import ACTIVE, SINK, WALL

# These functions are inlined into the kernels of grainflow.kernels.continuum2d, whose numba
# cache is keyed on that file: after editing this one, remove the cached kernels
# (src/grainflow/kernels/__pycache__/continuum2d.*.nb[ic]) or they keep the old code.

__all__ = ["AXIS", "DIRECTIONS", "NORM", "SQRT2", "axis_drop", "edge_drop", "slope"]

#: The two ways to take ``G`` (see the module notes).
NORM, AXIS = 0, 1

SQRT2 = math.sqrt(2.0)

#: The eight mesh directions ``(dk, di)`` (k along y, i along x), counter-clockwise from east:
#: E, NE, N, NW, W, SW, S, SE. Even entries are axes, odd ones diagonals.
DIRECTIONS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
_DK = np.array([d[0] for d in DIRECTIONS], dtype=np.int64)
_DI = np.array([d[1] for d in DIRECTIONS], dtype=np.int64)


@njit(cache=True, inline="always")
def _limited(a: float, b: float) -> float:
    """The limited second difference: ``2*a*b/(a + b)`` (van Leer's harmonic mean) when ``a``
    and ``b`` have the same sign, else 0."""
    if a * b > 0.0:
        return 2.0 * a * b / (a + b)
    return 0.0


@njit(cache=True, inline="always")
def _edge_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, d: int
               ) -> float:
    kn, i_n = k + _DK[d], i + _DI[d]
    kind = kinds[kn, i_n]
    if kind == WALL:
        return -np.inf
    if kind == SINK:
        return u[k, i] / edges[d, k, i]
    return u[k, i] - u[kn, i_n]


@njit(cache=True)
def edge_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, d: int
              ) -> float:
    """The first-order drop from node ``(k, i)`` toward direction ``d`` (an axis), per ``dx``
    of the link: ``u - u_d``, or ``u/theta`` toward a sink; ``-inf`` toward a wall."""
    return _edge_drop(u, kinds, edges, k, i, d)


@njit(cache=True, inline="always")
def _ray(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, d: int
         ) -> float:
    """Downward slope (times ``dx``) along direction ``d``, second order where the stencil
    stays on the table; NaN toward a wall."""
    dk, di = _DK[d], _DI[d]
    kn, i_n = k + dk, i + di
    kind = kinds[kn, i_n]
    h = 1.0 if d % 2 == 0 else SQRT2
    if kind == WALL:
        return np.nan
    c = u[k, i]
    if kind == SINK:
        return c / (edges[d, k, i] * h)
    un = u[kn, i_n]
    drop = c - un
    # an active node is never on the border, so the node beyond it and the opposite one exist
    if kinds[kn + dk, i_n + di] == ACTIVE and kinds[k - dk, i - di] == ACTIVE:
        drop += 0.5 * _limited(c - 2.0 * un + u[kn + dk, i_n + di],
                               u[k - dk, i - di] - 2.0 * c + un)
    return drop / h


@njit(cache=True, inline="always")
def _octant(sa: float, sg: float) -> float:
    """Steepest descent (times ``dx``) of the plane with downward slopes ``sa`` along an axis
    and ``sg`` along the diagonal beside it, within the octant between them."""
    if math.isnan(sa):
        return 0.0 if math.isnan(sg) else sg
    if math.isnan(sg):
        return sa
    q = SQRT2 * sg - sa
    if sa > 0.0 and 0.0 <= q <= sa:
        return math.sqrt(sa * sa + q * q)
    return sa if sa > sg else sg


@njit(cache=True, inline="always")
def axis_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int) -> float:
    """The steepest first-order axis drop at node ``(k, i)``, ``>= 0`` (``G`` of ``AXIS``
    times ``dx``, and a lower bound of ``G`` under ``NORM``)."""
    return max(0.0, _edge_drop(u, kinds, edges, k, i, 0), _edge_drop(u, kinds, edges, k, i, 2),
               _edge_drop(u, kinds, edges, k, i, 4), _edge_drop(u, kinds, edges, k, i, 6))


@njit(cache=True, inline="always")
def slope(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, dx: float,
          gradient: int) -> float:
    """``G`` at the active node ``(k, i)`` (see the module notes), ``>= 0``."""
    g = axis_drop(u, kinds, edges, k, i)  # AXIS, and the floor of NORM
    if gradient == AXIS:
        return g / dx
    s0 = _ray(u, kinds, edges, k, i, 0)
    s1 = _ray(u, kinds, edges, k, i, 1)
    s2 = _ray(u, kinds, edges, k, i, 2)
    s3 = _ray(u, kinds, edges, k, i, 3)
    s4 = _ray(u, kinds, edges, k, i, 4)
    s5 = _ray(u, kinds, edges, k, i, 5)
    s6 = _ray(u, kinds, edges, k, i, 6)
    s7 = _ray(u, kinds, edges, k, i, 7)
    g = max(g, _octant(s0, s1), _octant(s0, s7), _octant(s2, s1), _octant(s2, s3))
    g = max(g, _octant(s4, s3), _octant(s4, s5), _octant(s6, s5), _octant(s6, s7))
    return g / dx

