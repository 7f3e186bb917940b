"""Compiled 2-D tendencies of the continuum models: Hadeler-Kuttler and the modified model.

The 2-D forms (Section 8 and the paper's HK in two dimensions), with a source ``f >= 0``::

    HK:        v_t = beta*div(v*grad u) - gamma*(alpha - G)*v + f,   u_t = gamma*(alpha - G)*v
    modified:  v_t = beta*grad u . grad v - gamma*(alpha - G)*v + f  (8.5),
               u_t = gamma*(alpha - G)*v                              (8.6)

``G`` is the slope of :mod:`grainflow.kernels.gradient2d`: ``|grad u|`` from a limited
second-order reconstruction over the eight mesh directions, the largest directional
derivative where ``u`` has a kink (``gradient = NORM``), or the steepest axis drop
(``gradient = AXIS``, the continuum counterpart of (8.4)).

The exchange is ``gamma*max(alpha - G, 0)*v``: (8.4) bounds only the axis slopes, so admissible
data may have ``|grad u|`` up to ``sqrt(2)*alpha``, where (1.4) would erode the standing layer;
grainflow does not erode it.

Node kinds as in :mod:`grainflow.kernels.discrete2d` (0 sink, 1 on the table, 2 wall): only
nodes on the table change; the direction toward a wall is ignored (no flux through it, no slope
toward it); a sink receives what flows into it (outflow) and sends nothing. The drop toward a
sink is taken to the table's edge, ``u/theta`` with ``theta = edges[d, k, i]`` the fraction of
the link at which the table ends (:func:`grainflow.kernels.gradient2d.edge_drop`), in the
exchange and in the transport alike. Parallel over rows, no allocation; the outflow rate is
summed per row, then in row order.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL, WALL
from grainflow.kernels.gradient2d import axis_drop, edge_drop, slope

__all__ = ["exchange_rate", "hk_tendency", "modified_tendency", "reach", "transport_rate"]

_AXES = np.array([0, 2, 4, 6], dtype=np.int64)  # E, N, W, S in gradient2d.DIRECTIONS
_DK = np.array([0, 1, 0, -1], dtype=np.int64)
_DI = np.array([1, 0, -1, 0], dtype=np.int64)


@njit(cache=True, parallel=True)
def exchange_rate(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
                  reach: np.ndarray, dx: float, alpha: float, gamma: float, gradient: int,
                  du: np.ndarray) -> None:
    """``du = gamma*reach*max(alpha - G, 0)*v`` on the table, ``0`` elsewhere.

    ``reach`` is 1 except at a node whose link to a sink ends on the table's edge within a
    cell, where it is the shortest such link over ``dx`` (:func:`reach`): a forward Euler
    stage with ``dt*gamma*max v <= dx`` then lifts no node above the critical slope toward
    the edge.
    """
    ny, nx = u.shape
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                du[k, i] = 0.0
            else:
                g = slope(u, kinds, edges, k, i, dx, gradient)
                du[k, i] = gamma * reach[k, i] * max(alpha - g, 0.0) * v[k, i]


@njit(cache=True, parallel=True)
def hk_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray,
                edges: np.ndarray, reach: np.ndarray, dx: float, alpha: float, beta: float,
                gamma: float, gradient: int, du: np.ndarray, dv: np.ndarray, rows: np.ndarray
                ) -> float:
    """Hadeler-Kuttler in 2-D, finite volumes: ``beta*div(v*grad u)`` in flux form, upwind.

    The flux through the face between a node and its neighbour is ``beta*drop/dx*v_up`` (per
    unit length of face), ``drop = u - u_nb`` (``u/theta`` toward a sink), ``v_up`` taken on
    the higher side; ``dv = -sum(fluxes)/dx - du + f``. Returns the outflow rate
    ``dx*sum(fluxes into sinks)`` (mass per unit time).
    """
    ny, nx = u.shape
    exchange_rate(u, v, kinds, edges, reach, dx, alpha, gamma, gradient, du)
    inv = 1.0 / dx
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                dv[k, i] = 0.0
                continue
            vc = v[k, i]
            net = 0.0
            for a in range(4):
                kn, i_n = k + _DK[a], i + _DI[a]
                kind = kinds[kn, i_n]
                if kind == WALL:
                    continue
                g = edge_drop(u, kinds, edges, k, i, _AXES[a]) * inv
                if g > 0.0:
                    q = beta * g * vc
                    net += q
                    if kind == SINK:
                        out_row += q
                else:
                    net += beta * g * v[kn, i_n]  # inflow from a higher neighbour
            dv[k, i] = -net * inv - du[k, i] + f[k, i]
        rows[k] = out_row
    total = 0.0
    for k in range(ny):
        total += rows[k]
    return total * dx


@njit(cache=True, parallel=True)
def modified_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray,
                      edges: np.ndarray, reach: np.ndarray, dx: float, alpha: float,
                      beta: float, gamma: float, gradient: int, du: np.ndarray, dv: np.ndarray,
                      rows: np.ndarray) -> float:
    """Modified model (8.5)-(8.6): ``beta*grad u . grad v`` upwinded over the four faces.

    ``dv = beta/dx**2 * sum_nb rise_nb*(v_nb - v) - du + f`` over the neighbours higher by
    more than ``eps = TIE_RTOL*alpha*dx``: each brings its rolling layer at the speed of the
    slope between them (a positive combination, so ``max(u + v)`` obeys a discrete maximum
    principle, Prop. 2.1). A node that no neighbour is higher than (an apex, a ridge, the edge
    of a plateau) is where the characteristics start: what rolls there leaves down every
    falling direction at the speed of its slope, ``dv = -beta/dx**2 * sum(drops)*v - du + f``
    (the flux form of HK at that node, the discrete models' peak). Returns the flux rate
    ``beta*sum(drop*v)`` over the faces toward sinks (the advective form is not conservative).
    """
    ny, nx = u.shape
    exchange_rate(u, v, kinds, edges, reach, dx, alpha, gamma, gradient, du)
    c = beta / (dx * dx)
    eps = TIE_RTOL * alpha * dx
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                dv[k, i] = 0.0
                continue
            vc = v[k, i]
            acc = 0.0
            fed = False
            drops = 0.0
            for a in range(4):
                kn, i_n = k + _DK[a], i + _DI[a]
                kind = kinds[kn, i_n]
                if kind == WALL:
                    continue
                d = edge_drop(u, kinds, edges, k, i, _AXES[a])
                if d < -eps:
                    fed = True
                    acc -= d * (v[kn, i_n] - vc)
                elif d > 0.0:
                    drops += d
                    if kind == SINK:
                        out_row += d * vc
            if not fed:
                acc = -drops * vc
            dv[k, i] = c * acc - du[k, i] + f[k, i]
        rows[k] = out_row
    total = 0.0
    for k in range(ny):
        total += rows[k]
    return beta * total


@njit(cache=True, parallel=True)
def transport_rate(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, reach: np.ndarray,
                   dx: float, alpha: float, gamma: float, beta: float, downhill: bool) -> float:
    """Largest ``beta*(sum of drops, or of rises)/dx**2 + gamma*reach*max(alpha - G0, 0)``.

    ``downhill`` sums the drops toward lower neighbours (what leaves a node in HK's flux form),
    otherwise the rises toward neighbours higher by more than ``eps`` (the upwind weights of the
    modified model), or, at a node no neighbour is higher than, its drops (what leaves it).
    ``G0`` is the steepest axis drop over ``dx``, a lower bound of ``G`` under either option
    (:func:`grainflow.kernels.gradient2d.slope`), so the rate bounds the exchange's. One
    forward Euler stage keeps ``v >= 0`` (a convex combination for the modified model) for
    ``dt <= 1/rate``.
    """
    ny, nx = u.shape
    c = beta / (dx * dx)
    eps = TIE_RTOL * alpha * dx
    worst = 0.0
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                continue
            drops = 0.0
            rises = 0.0
            for a in range(4):
                if kinds[k + _DK[a], i + _DI[a]] == WALL:
                    continue
                d = edge_drop(u, kinds, edges, k, i, _AXES[a])
                if d > 0.0:
                    drops += d
                elif d < -eps:
                    rises -= d
            total = drops if downhill or rises == 0.0 else rises
            steepest = axis_drop(u, kinds, edges, k, i) / dx
            ex = gamma * reach[k, i] * max(alpha - steepest, 0.0)
            worst = max(worst, c * total + ex)
    return worst

def reach(kinds: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Per node: the shortest link (over ``dx``) from it to the table's edge, at most 1.

    ``min(1, theta_d*h_d)`` over the directions ``d`` toward a sink, ``h_d`` = 1 along the
    axes and ``sqrt(2)`` along the diagonals; 1 at nodes with no sink neighbour and off the
    table.
    """
    from grainflow.kernels.gradient2d import DIRECTIONS, SQRT2

    out = np.ones(kinds.shape)
    inner = (slice(1, -1), slice(1, -1))
    active = kinds[inner] == ACTIVE
    for d, (dk, di) in enumerate(DIRECTIONS):
        nb = kinds[1 + dk: kinds.shape[0] - 1 + dk, 1 + di: kinds.shape[1] - 1 + di]
        h = 1.0 if d % 2 == 0 else SQRT2
        link = np.where(active & (nb == SINK), edges[d][inner] * h, 1.0)
        out[inner] = np.minimum(out[inner], link)
    return out
