"""Compiled 1-D tendencies of the continuum models (BCRE, Hadeler-Kuttler, modified).

Each model is written once, as a function of one node and its two neighbours (``_hk_node``,
``_modified_node``, ``_bcre_node``); its tendency kernel (:data:`TENDENCY`) loops it over the
interior, and :func:`fused_stage` fuses it with one stage of the explicit SSP Runge-Kutta schemes
that advance these models (the stepper's compiled loop, :mod:`grainflow.kernels.loop`, calls
it). A model is named by its code (:data:`HK`, :data:`MODIFIED`, :data:`BCRE`) and one transport
coefficient ``coef``: ``beta`` for HK and the modified model, the grain speed ``s`` for BCRE.

The edge nodes ``0`` and ``n`` hold ``u = v = 0``: their derivatives are zero, and the flux that
the transport sends into them is the outflow, returned as a *rate* (mass per unit time). No
kernel allocates.

Shared discretisation of the exchange term ``gamma*(alpha - |u_x|)*v`` of (1.2), (1.4), (2.5):
``|u_x|`` is the upwind (Godunov, Rouy-Tourin) approximation of the eikonal term,

    |u_x|_i = max(u_i - u_{i-1}, u_i - u_{i+1}, 0) / dx,

the steepest downward one-sided slope at node ``i`` (the same slope that decides deposition in
the discrete model (4.1)). With it, the explicit update of ``u`` is monotone and keeps
``|u_x| <= alpha`` under ``dt*gamma*max(v) <= dx``. The exchange is *not* clipped: where
``|u_x|_i > alpha`` it is negative (the standing layer erodes), and the stepper's checks report it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from grainflow.kernels.constants import TIE_RTOL

__all__ = [
    "BCRE",
    "HK",
    "MODIFIED",
    "TENDENCY",
    "bcre_tendency",
    "fused_stage",
    "hk_tendency",
    "modified_tendency",
    "stable_step",
    "step_bound",
]

#: Model codes of the compiled kernels.
HK, MODIFIED, BCRE = 0, 1, 2


@njit(cache=True)
def _exchange(ul: float, ui: float, ur: float, vi: float, inv: float, alpha: float,
              gamma: float) -> float:
    """``gamma*(alpha - |u_x|_i)*v_i`` with the Godunov slope."""
    s = max(ui - ul, ui - ur, 0.0)
    return gamma * (alpha - s * inv) * vi


@njit(cache=True)
def _hk_node(ul: float, ui: float, ur: float, vl: float, vi: float, vr: float, fi: float,
             inv: float, alpha: float, beta: float, gamma: float) -> tuple[float, float]:
    """(1.4), (1.3) at one node: ``dv = -(q_{i+1/2} - q_{i-1/2})/dx - du + f``.

    Flux through ``i+1/2``: ``q = -beta*(u_{i+1} - u_i)/dx * v_up``, ``v_up`` on the higher
    side, so ``-(q_{i+1/2} - q_{i-1/2})/dx = beta/dx^2 * (h_{i+1/2} - h_{i-1/2})`` with
    ``h = (u_{i+1} - u_i)*v_up``; both nodes of an interface compute the same ``h``.
    """
    du = _exchange(ul, ui, ur, vi, inv, alpha, gamma)
    gr = ur - ui
    gl = ui - ul
    hr = gr * vr if gr > 0.0 else gr * vi
    hl = gl * vi if gl > 0.0 else gl * vl
    return du, (hr - hl) * (beta * inv * inv) - du + fi


@njit(cache=True)
def _modified_node(ul: float, ui: float, ur: float, vl: float, vi: float, vr: float, fi: float,
                   inv: float, alpha: float, beta: float, gamma: float) -> tuple[float, float]:
    """(2.5), (2.4) at one node.

    ``dv = beta/dx^2 * sum_nb rise_nb*(v_nb - v_i) - du + f`` over the neighbours higher by
    more than ``eps = TIE_RTOL*alpha*dx``; at a node that neither neighbour is higher than (a
    peak, the edge of a plateau), ``dv = -beta/dx^2 * (sum of drops)*v_i - du + f``: what rolls
    there leaves down both sides (the discrete models' peak, HK's flux form at that node).
    """
    du = _exchange(ul, ui, ur, vi, inv, alpha, gamma)
    eps = TIE_RTOL * alpha / inv
    al = ul - ui
    ar = ur - ui
    if al > eps or ar > eps:
        acc = (al * (vl - vi) if al > eps else 0.0) + (ar * (vr - vi) if ar > eps else 0.0)
    else:
        acc = -((-al if al < 0.0 else 0.0) + (-ar if ar < 0.0 else 0.0)) * vi
    return du, acc * (beta * inv * inv) - du + fi


@njit(cache=True)
def _bcre_node(ul: float, ui: float, ur: float, vl: float, vi: float, vr: float, fi: float,
               inv: float, alpha: float, s: float, gamma: float) -> tuple[float, float]:
    """(1.2), (1.1) at one node: ``dv = s*(v_{i+1} - v_i)/dx - du + f`` (upwind from the right)."""
    du = _exchange(ul, ui, ur, vi, inv, alpha, gamma)
    return du, (vr - vi) * (s * inv) - du + fi


@njit(cache=True)
def _node(model: int, u: np.ndarray, v: np.ndarray, f: np.ndarray, i: int, inv: float,
          alpha: float, coef: float, gamma: float) -> tuple[float, float]:
    """``(du_i, dv_i)`` of the model with code ``model`` at the interior node ``i``."""
    # the loads stay in the calls: unpacked into locals first, the loops run 20 % slower
    if model == HK:
        return _hk_node(u[i - 1], u[i], u[i + 1], v[i - 1], v[i], v[i + 1], f[i], inv, alpha,
                        coef, gamma)
    if model == MODIFIED:
        return _modified_node(u[i - 1], u[i], u[i + 1], v[i - 1], v[i], v[i + 1], f[i], inv,
                              alpha, coef, gamma)
    return _bcre_node(u[i - 1], u[i], u[i + 1], v[i - 1], v[i], v[i + 1], f[i], inv, alpha,
                      coef, gamma)


@njit(cache=True)
def edge_outflow(model: int, u: np.ndarray, v: np.ndarray, dx: float, coef: float) -> float:
    """The rate at which the transport sends matter into the edge nodes (off the table).

    HK: ``q_{n-1/2} - q_{1/2}``, the flux form's edge fluxes (nothing enters from an edge:
    its ``v`` is zero). Modified: ``beta*max(u_1 - u_0, 0)/dx*v_1`` and its mirror. BCRE:
    ``s*v_1`` over the left edge.
    """
    n = u.shape[0] - 1
    if model == BCRE:
        return coef * v[1]
    if model == HK:
        gl = u[1] - u[0]
        hl = gl * v[1] if gl > 0.0 else gl * v[0]
        gr = u[n] - u[n - 1]
        hr = gr * v[n] if gr > 0.0 else gr * v[n - 1]
        return (hl - hr) * (coef / dx)
    out = 0.0
    if u[1] > u[0]:
        out += (u[1] - u[0]) * v[1]
    if u[n - 1] > u[n]:
        out += (u[n - 1] - u[n]) * v[n - 1]
    return coef * out / dx


@njit(cache=True)
def _tendency(model: int, u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float,
              coef: float, gamma: float, du: np.ndarray, dv: np.ndarray) -> float:
    """Fill ``du``, ``dv`` with the model's semi-discrete derivatives; return the outflow rate.

    Called with a constant ``model`` (the per-model kernels below): numba then compiles a loop
    for that model alone. With a code known only at run time the choice stays inside the loop,
    several times slower.
    """
    n = u.shape[0] - 1
    inv = 1.0 / dx
    du[0] = du[n] = dv[0] = dv[n] = 0.0
    for i in range(1, n):
        du[i], dv[i] = _node(model, u, v, f, i, inv, alpha, coef, gamma)
    return edge_outflow(model, u, v, dx, coef)


@njit(cache=True, inline="always")
def fused_stage(model: int, a: float, b: float, dt: float, u0: np.ndarray, v0: np.ndarray,
              cu: np.ndarray, cv: np.ndarray, f: np.ndarray, dx: float, alpha: float, coef: float,
              gamma: float, u_out: np.ndarray, v_out: np.ndarray) -> float:
    """One SSP stage ``y_out = a*y0 + b*(y + dt*L(y))`` with ``L`` the model's tendency at ``y``.

    The same arithmetic as :func:`_tendency` followed by
    :func:`grainflow.kernels.stages.ssp_stage`, in one pass; ``u_out``, ``v_out`` must not be
    ``cu``, ``cv``. Returns the outflow rate of ``y``. Inlined where it is called, so that
    ``model`` is a constant of the caller (see :func:`_tendency`): compiled as a function of
    its own, it ran slower inside the compiled loop than alone, and a 1-D ``hk`` step took
    8.9 µs instead of 5.7 (``benchmarks/breakdown.py --line``).
    """
    n = cu.shape[0] - 1
    inv = 1.0 / dx
    for i in (0, n):
        u_out[i] = a * u0[i] + b * (cu[i] + dt * 0.0)
        v_out[i] = a * v0[i] + b * (cv[i] + dt * 0.0)
    if a == 0.0 and b == 1.0:  # forward Euler: the same values without the convex combination
        for i in range(1, n):
            du, dv = _node(model, cu, cv, f, i, inv, alpha, coef, gamma)
            u_out[i] = cu[i] + dt * du
            v_out[i] = cv[i] + dt * dv
    else:
        for i in range(1, n):
            du, dv = _node(model, cu, cv, f, i, inv, alpha, coef, gamma)
            u_out[i] = a * u0[i] + b * (cu[i] + dt * du)
            v_out[i] = a * v0[i] + b * (cv[i] + dt * dv)
    return edge_outflow(model, cu, cv, dx, coef)


@njit(cache=True)
def hk_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float,
                beta: float, gamma: float, du: np.ndarray, dv: np.ndarray) -> float:
    """Hadeler-Kuttler (1.3)-(1.4), finite-volume upwind form of ``beta*(v*u_x)_x``.

    The mass flux through the interface ``i+1/2`` is ``q = -beta*g*v_up`` with
    ``g = (u_{i+1} - u_i)/dx`` and ``v_up`` the rolling layer on the higher side (matter moves
    downhill). ``dv_i = -(q_{i+1/2} - q_{i-1/2})/dx - du_i + f_i``. The edge interfaces take
    ``v_up = v_1`` (resp. ``v_{n-1}``) when the flow leaves the table and ``v_edge = 0`` when it
    would enter, so nothing ever enters; the returned outflow rate is
    ``q_{n-1/2} - q_{1/2} >= 0``.
    """
    return _tendency(HK, u, v, f, dx, alpha, beta, gamma, du, dv)


@njit(cache=True)
def modified_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float,
                      beta: float, gamma: float, du: np.ndarray, dv: np.ndarray) -> float:
    """Modified model (2.4)-(2.5): upwind advective form of ``beta*v_x*u_x``.

    ``dv_i = beta/dx^2 * sum_{nb} max(u_nb - u_i, 0)*(v_nb - v_i) - du_i + f_i``: each
    higher neighbour brings its rolling layer at the speed ``beta*|u_x|`` of the slope between
    them (first-order upwind for ``v_t + c*v_x = 0``, ``c = -beta*u_x``). A positive
    combination of differences, so ``max(u+v)`` obeys a discrete maximum principle (Prop. 2.1).
    The returned rate is the flux ``beta*max(u_1 - u_0, 0)/dx*v_1`` (and its mirror) through the
    edge interfaces; the advective form does not conserve mass in the interior (the dropped
    term ``beta*v*u_xx`` is exactly its mass defect), so ``ledger_error`` is not zero.
    """
    return _tendency(MODIFIED, u, v, f, dx, alpha, beta, gamma, du, dv)


@njit(cache=True)
def bcre_tendency(u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, alpha: float,
                  s: float, gamma: float, du: np.ndarray, dv: np.ndarray) -> float:
    """BCRE (1.1)-(1.2): ``v_t = s*v_x - exchange + f``, upwind from the right (``s > 0``).

    Grains roll left at the constant speed ``s`` whatever the slope. In flux form the flux
    through ``i+1/2`` is ``-s*v_{i+1}``; the node ``n`` feeds nothing (``v_n = 0``) and node 1
    sends ``s*v_1`` over the left edge: that is the returned outflow rate.
    """
    return _tendency(BCRE, u, v, f, dx, alpha, s, gamma, du, dv)


@njit(cache=True)
def _drain_rate(ul: float, ui: float, ur: float, sign: float, c: float, gi: float,
                ga: float, eps: float) -> float:
    """``c*(sum of drops) + max(ga - gi*|u_x|*dx, 0)`` at one node.

    ``sign = -1``: the rises above ``eps`` in place of the drops, or the drops at a node that
    no neighbour is higher than (the modified model).
    """
    dl = ui - ul
    dr = ui - ur
    drops = (dl if dl > 0.0 else 0.0) + (dr if dr > 0.0 else 0.0)
    total = drops
    if sign < 0.0:
        rises = (-dl if -dl > eps else 0.0) + (-dr if -dr > eps else 0.0)
        total = rises if rises > 0.0 else drops
    s = dl if dl > dr else dr
    s = s if s > 0.0 else 0.0
    ex = ga - gi * s
    return c * total + (ex if ex > 0.0 else 0.0)


@njit(cache=True)
def step_bound(rate: float, vmax: float, dx: float, gamma: float) -> float:
    """``min(1/rate, dx/(gamma*vmax))``, each bound only where it binds (``inf`` if neither).

    ``rate`` is the largest rate at which one forward Euler stage drains a node's rolling layer
    (``dt <= 1/rate`` keeps ``v >= 0``); ``dx/(gamma*vmax)`` keeps the slope bound and ``u``
    non-decreasing.
    """
    bound = np.inf
    if rate > 0.0:
        bound = 1.0 / rate
    if vmax > 0.0:
        bound = min(bound, dx / (gamma * vmax))
    return bound


@njit(cache=True)
def _nonnegative_max(a: np.ndarray, slot: np.ndarray) -> float:
    """``max(0, max(a))`` of a finite array, over the int64 view of its bits.

    For non-negative IEEE doubles the bit patterns order as the numbers do, and negative ones
    read as negative integers, so this is exact; the integer reduction vectorises where a
    floating-point one does not. ``slot`` (one float) turns the bits back into the number.
    """
    bits = a.view(np.int64)
    top = 0
    for i in range(bits.shape[0]):
        top = bits[i] if bits[i] > top else top
    slot.view(np.int64)[0] = top
    return slot[0]


@njit(cache=True)
def drain_rate(model: int, u: np.ndarray, dx: float, alpha: float, coef: float, gamma: float,
               scratch: np.ndarray) -> float:
    """The largest rate at which one forward Euler stage drains a node's rolling layer.

    The largest ``beta*(sum of drops)/dx^2 + gamma*max(alpha - |u_x|, 0)`` over the interior
    nodes (HK: the drops toward lower neighbours, what leaves a node in the flux form; modified:
    the rises toward higher neighbours, its upwind weights, or the drops at a peak; BCRE: the
    constant ``s/dx + gamma*alpha``), for a finite state; forward Euler keeps ``v >= 0`` for
    ``dt <= 1/rate``. ``scratch`` holds one more element than
    ``u``: the rate of each node, and a slot.
    """
    n = u.shape[0] - 1
    rates, slot = scratch[: n + 1], scratch[n + 1:]
    if model == BCRE:
        return coef / dx + gamma * alpha
    c, gi, ga = coef / (dx * dx), gamma / dx, gamma * alpha
    sign = 1.0 if model == HK else -1.0
    eps = TIE_RTOL * alpha * dx
    rates[0] = rates[n] = 0.0
    for i in range(1, n):
        rates[i] = _drain_rate(u[i - 1], u[i], u[i + 1], sign, c, gi, ga, eps)
    return _nonnegative_max(rates, slot)


@njit(cache=True)
def stable_step(model: int, u: np.ndarray, v: np.ndarray, dx: float, alpha: float, coef: float,
                gamma: float, scratch: np.ndarray) -> float:
    """Largest forward Euler step of the model keeping its guarantees (:func:`step_bound`):
    its :func:`drain_rate` and ``max v``."""
    worst = drain_rate(model, u, dx, alpha, coef, gamma, scratch)
    return step_bound(worst, _nonnegative_max(v, scratch[u.shape[0]:]), dx, gamma)


#: The tendency kernel of each model code.
TENDENCY = {HK: hk_tendency, MODIFIED: modified_tendency, BCRE: bcre_tendency}
