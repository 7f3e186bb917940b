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

from typing import Any

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL, WALL
from grainflow.kernels.gradient2d import axis_drop, edge_drop, slope

__all__ = ["HK_STAGE", "MODIFIED_STAGE", "hk_tendency", "modified_tendency", "reach",
           "transport_rate", "unfolded"]

_AXES = np.array([0, 2, 4, 6], dtype=np.int64)  # E, N, W, S in gradient2d.DIRECTIONS
_DK = np.array([0, 1, 0, -1], dtype=np.int64)
_DI = np.array([1, 0, -1, 0], dtype=np.int64)


@njit(cache=True, inline="always")
def _exchange(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
              reach: np.ndarray, k: int, i: int, dx: float, alpha: float, gamma: float,
              gradient: int) -> float:
    """``gamma*reach*max(alpha - G, 0)*v`` at the active node ``(k, i)``.

    ``reach`` is 1 except at a node whose link to a sink ends on the table's edge within a
    cell, where it is the shortest such link over ``dx`` (:func:`reach`): a forward Euler
    stage with ``dt*gamma*max v <= dx`` then lifts no node above the critical slope toward
    the edge.
    """
    g = slope(u, kinds, edges, k, i, dx, gradient)
    return gamma * reach[k, i] * max(alpha - g, 0.0) * v[k, i]


@njit(cache=True, inline="always")
def _hk_node(u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
             reach: np.ndarray, k: int, i: int, dx: float, alpha: float, beta: float,
             gamma: float, gradient: int, out: float) -> tuple[float, float, float]:
    """``(du, dv, out)`` of HK at the active node ``(k, i)``; the fluxes into sinks are added
    to ``out`` (one by one, so that a row's sum does not depend on how it is cut up).

    The flux through the face between a node and its neighbour is ``beta*drop/dx*v_up`` (per
    unit length of face), ``drop = u - u_nb`` (``u/theta`` toward a sink), ``v_up`` taken on
    the higher side; ``dv = -sum(fluxes)/dx - du + f``.
    """
    du = _exchange(u, v, kinds, edges, reach, k, i, dx, alpha, gamma, gradient)
    inv = 1.0 / dx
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
                out += q
        else:
            net += beta * g * v[kn, i_n]  # inflow from a higher neighbour
    return du, -net * inv - du + f[k, i], out


@njit(cache=True, inline="always")
def _modified_node(u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray,
                   edges: np.ndarray, reach: np.ndarray, k: int, i: int, dx: float,
                   alpha: float, beta: float, gamma: float, gradient: int, out: float
                   ) -> tuple[float, float, float]:
    """``(du, dv, out)`` of the modified model at the active node ``(k, i)``; ``drop*v`` over
    each face toward a sink is added to ``out``.

    ``dv = beta/dx**2 * sum_nb rise_nb*(v_nb - v) - du + f`` over the neighbours higher by
    more than ``eps = TIE_RTOL*alpha*dx``; at a node no neighbour is higher than,
    ``dv = -beta/dx**2 * sum(drops)*v - du + f``.
    """
    du = _exchange(u, v, kinds, edges, reach, k, i, dx, alpha, gamma, gradient)
    c = beta / (dx * dx)
    eps = TIE_RTOL * alpha * dx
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
                out += d * vc
    if not fed:
        acc = -drops * vc
    return du, c * acc - du + f[k, i], out


@njit(cache=True, inline="always")
def _outflow(hk: bool, rows: np.ndarray, dx: float, beta: float) -> float:
    """The outflow rate from the per-row sums of a node function's ``out``, in row order."""
    total = 0.0
    for k in range(rows.shape[0]):
        total += rows[k]
    return total * dx if hk else beta * total


def _stage_of(node: Any, hk: bool) -> Any:
    """The fused SSP stage of a model, a loop over the table of its node function ``node``,
    compiled for that model alone; with ``raw``, the model's tendency instead.

    The tendency is the same kernel (with ``raw`` it writes ``du``, ``dv`` into ``u_out``,
    ``v_out``), so that the two are compiled once: each takes numba about a minute."""

    @njit(cache=True, parallel=True)
    def stage(a: float, b: float, dt: float, u0: np.ndarray, v0: np.ndarray, cu: np.ndarray,
              cv: np.ndarray, f: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
              reach: np.ndarray, dx: float, alpha: float, beta: float, gamma: float,
              gradient: int, u_out: np.ndarray, v_out: np.ndarray, rows: np.ndarray,
              raw: bool) -> float:
        ny, nx = cu.shape
        for k in prange(ny):
            out_row = 0.0
            for i in range(nx):
                if kinds[k, i] != ACTIVE:
                    du = dv = 0.0
                else:
                    du, dv, out_row = node(cu, cv, f, kinds, edges, reach, k, i, dx, alpha,
                                           beta, gamma, gradient, out_row)
                if raw:
                    u_out[k, i] = du
                    v_out[k, i] = dv
                else:
                    u_out[k, i] = a * u0[k, i] + b * (cu[k, i] + dt * du)
                    v_out[k, i] = a * v0[k, i] + b * (cv[k, i] + dt * dv)
            rows[k] = out_row
        return _outflow(hk, rows, dx, beta)

    return stage


@njit("boolean(boolean)", cache=True)
def unfolded(flag: bool) -> bool:
    """``flag`` as a value numba does not know when it compiles: a constant ``True`` or
    ``False`` passed as ``raw`` would compile the stage once for each."""
    return flag


#: The fused SSP stage of each model, HK's and the modified model's: ``y_out = a*y0 + b*(y +
#: dt*L(y))``, ``L`` the model's tendency at ``y``, in one pass (the arithmetic of
#: :func:`hk_tendency` or :func:`modified_tendency` followed by
#: :func:`grainflow.kernels.stages.ssp_stage`); ``u_out``, ``v_out`` must not be ``cu``, ``cv``
#: (they may be ``u0``, ``v0``, read at the node only). Returns the outflow rate of ``y``. The
#: last argument ``raw`` (pass it through :func:`unfolded`): write the tendency instead. The
#: compiled loop calls its own model's only, as a choice at run time would compile both.
HK_STAGE = _stage_of(_hk_node, True)
MODIFIED_STAGE = _stage_of(_modified_node, False)


@njit(cache=True)
def hk_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray,
                edges: np.ndarray, reach: np.ndarray, dx: float, alpha: float, beta: float,
                gamma: float, gradient: int, du: np.ndarray, dv: np.ndarray, rows: np.ndarray
                ) -> float:
    """Hadeler-Kuttler in 2-D, finite volumes: ``beta*div(v*grad u)`` in flux form, upwind.

    The flux through the face between a node and its neighbour is ``beta*drop/dx*v_up`` (per
    unit length of face), ``drop = u - u_nb`` (``u/theta`` toward a sink), ``v_up`` taken on
    the higher side; ``dv = -sum(fluxes)/dx - du + f``, ``du = gamma*reach*max(alpha - G, 0)*v``.
    Returns the outflow rate ``dx*sum(fluxes into sinks)`` (mass per unit time).
    """
    return HK_STAGE(0.0, 1.0, 0.0, u, v, u, v, f, kinds, edges, reach, dx, alpha, beta, gamma,
                    gradient, du, dv, rows, unfolded(True))


@njit(cache=True)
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
    return MODIFIED_STAGE(0.0, 1.0, 0.0, u, v, u, v, f, kinds, edges, reach, dx, alpha, beta,
                          gamma, gradient, du, dv, rows, unfolded(True))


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
