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

import textwrap
from typing import Any

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL, WALL
from grainflow.kernels.gradient2d import (
    SLOPE_IMPORTS,
    axis_drop,
    edge_drop,
    offsets,
    slope_source,
)

__all__ = ["HK_STAGE", "MODIFIED_STAGE", "hk_tendency", "modified_tendency", "reach",
           "transport_rate", "unfolded"]

_AXES = np.array([0, 2, 4, 6], dtype=np.int64)  # E, N, W, S in gradient2d.DIRECTIONS
_DK = np.array([0, 1, 0, -1], dtype=np.int64)
_DI = np.array([1, 0, -1, 0], dtype=np.int64)

#: The fused SSP stage of a model (see :data:`HK_STAGE`), written out for it: at each active
#: node of a row (``{name}_row``) the slope (``#SLOPE``,
#: :func:`grainflow.kernels.gradient2d.slope_source`) into ``G``, the exchange ``du =
#: gamma*reach*max(alpha - G, 0)*v`` (``reach``, :func:`reach`, is below 1 only where a link to
#: a sink ends on the table's edge within a cell: a forward Euler stage with ``dt*gamma*max v
#: <= dx`` then lifts no node above the critical slope toward the edge), then the model's
#: transport (``#NODE``) into ``dv``, adding what it sends into sinks to ``out_row`` one face
#: at a time (so that a row's sum does not depend on how it is cut up); the rows in parallel,
#: their outflows summed in row order.
_STAGE = """\
@njit(cache=True)
def {name}_row(a, b, dt, u0, v0, u, v, f, kinds, edges, reach, dx, alpha, beta, gamma,
               gradient, u_out, v_out, raw, k):
    nx = u.shape[1]
    out_row = 0.0
    for i in range(nx):
        if kinds[k, i] != ACTIVE:
            du = dv = 0.0
        else:
#SLOPE
            du = gamma * reach[k, i] * max(alpha - G, 0.0) * v[k, i]
#NODE
        if raw:
            u_out[k, i] = du
            v_out[k, i] = dv
        else:
            u_out[k, i] = a * u0[k, i] + b * (u[k, i] + dt * du)
            v_out[k, i] = a * v0[k, i] + b * (v[k, i] + dt * dv)
    return out_row


@njit(cache=True, parallel=True)
def {name}(a, b, dt, u0, v0, u, v, f, kinds, edges, reach, dx, alpha, beta, gamma, gradient,
           u_out, v_out, rows, raw):
    ny = u.shape[0]
    for k in prange(ny):
        rows[k] = {name}_row(a, b, dt, u0, v0, u, v, f, kinds, edges, reach, dx, alpha, beta,
                             gamma, gradient, u_out, v_out, raw, np.int64(k))
    total = 0.0
    for k in range(ny):
        total += rows[k]
    return {outflow}
"""

#: HK's transport at an active node: the flux through the face toward axis neighbour ``d`` is
#: ``beta*drop/dx*v_up`` (per unit length of face), ``drop = u - u_d`` (``u/theta`` toward a
#: sink, from ``c = u[k, i]``), ``v_up`` taken on the higher side; ``dv = -sum(fluxes)/dx - du
#: + f``. A face toward a wall carries nothing.
_HK_NODE = ("inv = 1.0 / dx\nvc = v[k, i]\nnet = 0.0\n", """\
kind = kinds[{k1}, {i1}]
if kind != WALL:
    gf = (c / edges[{d}, k, i] if kind == SINK else c - u[{k1}, {i1}]) * inv
    if gf > 0.0:
        q = beta * gf * vc
        net += q
        if kind == SINK:
            out_row += q
    else:
        net += beta * gf * v[{k1}, {i1}]  # inflow from a higher neighbour
""", "dv = -net * inv - du + f[k, i]\n", "total * dx")

#: The modified model's transport at an active node: ``dv = beta/dx**2 * sum_d rise_d*(v_d -
#: v) - du + f`` over the axis neighbours higher by more than ``eps = TIE_RTOL*alpha*dx``; at a
#: node no neighbour is higher than, ``dv = -beta/dx**2 * sum(drops)*v - du + f``; ``drop*v``
#: over each face toward a sink goes to ``out_row``. A face toward a wall is ignored.
_MODIFIED_NODE = ("coef = beta / (dx * dx)\neps = TIE_RTOL * alpha * dx\nvc = v[k, i]\n"
                  "acc = 0.0\nfed = False\ndrops = 0.0\n", """\
kind = kinds[{k1}, {i1}]
if kind != WALL:
    dd = c / edges[{d}, k, i] if kind == SINK else c - u[{k1}, {i1}]
    if dd < -eps:
        fed = True
        acc -= dd * (v[{k1}, {i1}] - vc)
    elif dd > 0.0:
        drops += dd
        if kind == SINK:
            out_row += dd * vc
""", "if not fed:\n    acc = -drops * vc\ndv = coef * acc - du + f[k, i]\n", "beta * total")


def _stage_source(name: str, node: tuple[str, str, str, str]) -> str:
    """:data:`_STAGE` written out for the model of ``node`` (its opening lines, its face
    written out for the four axes, its closing lines, its outflow from the rows' sum)."""
    opening, face, closing, outflow = node
    lines = opening
    for d in (0, 2, 4, 6):  # E, N, W, S: the order of the sums
        lines += face.format(**offsets(d))
    lines += closing
    text = _STAGE.format(name=name, outflow=outflow)
    text = text.replace("#SLOPE\n", slope_source("G", " " * 12))
    return text.replace("#NODE\n", textwrap.indent(lines, " " * 12))


def _stages() -> tuple[Any, Any]:
    from grainflow.kernels import written

    text = ('"""The fused SSP stages of the 2-D continuum models, written out by\n'
            'grainflow.kernels.continuum2d (do not edit)."""\n\n'
            f"{SLOPE_IMPORTS}\n\n{_stage_source('hk_stage', _HK_NODE)}\n\n"
            f"{_stage_source('modified_stage', _MODIFIED_NODE)}")
    module = written.load("continuum2d", text)
    return module.hk_stage, module.modified_stage


@njit("boolean(boolean)", cache=True)
def unfolded(flag: bool) -> bool:
    """``flag`` as a value numba does not know when it compiles: a constant ``True`` or
    ``False`` passed as ``raw`` would compile the stage once for each."""
    return flag


#: The fused SSP stage of each model, HK's and the modified model's, ``(a, b, dt, u0, v0, u,
#: v, f, kinds, edges, reach, dx, alpha, beta, gamma, gradient, u_out, v_out, rows, raw)``:
#: ``y_out = a*y0 + b*(y + dt*L(y))``, ``L`` the model's tendency at ``y = (u, v)``, in one
#: pass (the arithmetic of :func:`hk_tendency` or :func:`modified_tendency` followed by
#: :func:`grainflow.kernels.stages.ssp_stage`); ``u_out``, ``v_out`` must not be ``u``, ``v``
#: (they may be ``u0``, ``v0``, read at the node only). Returns the outflow rate of ``y``. The
#: last argument ``raw`` (pass it through :func:`unfolded`): write the tendency instead. The
#: compiled loop calls its own model's only, as a choice at run time would compile both.
#: Written out for each model (:data:`_STAGE`), a row of nodes a function of its own: numba
#: compiles it in 7 s, where the loop of inlined node and slope functions took it 48 s (its
#: parallel transformation copies the whole body of the loop at every pass), and it runs as
#: fast (about 55 ms a pass over 1025^2 nodes on one thread, either way; docs/performance.md).
HK_STAGE, MODIFIED_STAGE = _stages()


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
