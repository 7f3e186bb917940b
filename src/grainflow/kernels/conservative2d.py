"""Compiled step of the mass-conserving 2-D variant on a stencil of 4, 8 or 16 directions.

Arrays are indexed ``[k, i]``; ``kinds`` marks sinks, active nodes and walls
(:mod:`grainflow.kernels.constants`), ``opn`` the open directions of every active node as bits
(:mod:`grainflow.kernels.stencil`), ``dk``, ``di``, ``h`` the stencil's offsets and lengths (in
units of ``dx``). For a direction ``d`` of length ``h_d*dx`` the *reduced drop* is
``g_d = (u - u_nb)/h_d``, so the slope is ``g_d/dx``; a neighbour is lower when ``g_d`` exceeds
``eps = TIE_RTOL*alpha*dx``. With the four axis directions everything reduces to Section 8.

Matter crosses a segment only from its higher end to its lower one, so one signed number per
segment holds it: ``edges[e, k, i]`` is what goes from ``(k, i)`` along the forward direction
``e`` (negative: the other way). Every pass is a loop over rows in parallel; a pass only reads
what earlier passes wrote and every entry has one writer, so the results do not depend on the
threads. No kernel allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK

__all__ = ["LIMITER_SWEEPS", "deposit_rate", "step_conservative"]

#: Sweeps of the inflow limiter before a step is declared invalid.
LIMITER_SWEEPS = 64


@njit(cache=True, inline="always")
def _steepest(u: np.ndarray, opn: np.ndarray, dk: np.ndarray, di: np.ndarray, h: np.ndarray,
              k: int, i: int) -> float:
    """Largest reduced drop ``g_d`` of node ``(k, i)`` over its open directions (``-inf``)."""
    m = opn[k, i]
    c = u[k, i]
    top = -np.inf
    for d in range(dk.shape[0]):
        if (m >> d) & 1:
            top = max(top, (c - u[k + dk[d], i + di[d]]) / h[d])
    return top


@njit(cache=True, parallel=True)
def deposit_rate(
    u: np.ndarray, v: np.ndarray, kinds: np.ndarray, opn: np.ndarray, dk: np.ndarray,
    di: np.ndarray, h: np.ndarray, dt: float, dx: float, alpha: float, gamma: float,
    eps: float, u_new: np.ndarray, vs: np.ndarray,
) -> None:
    """Standing layer (8.1) at a finite rate, and the intermediate rolling layer ``v_*``.

    (8.1) sums the directional increments of (4.1), each weighted by its splitting coefficient;
    only the steepest directions have one, and they share the slope ``s``, so a node keeps
    ``gamma*dt*(alpha - s)*v``, with ``s = 0`` where no neighbour is lower (flat or cavity).
    """
    ny, nx = u.shape
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                u_new[k, i] = u[k, i]
                vs[k, i] = 0.0
                continue
            top = _steepest(u, opn, dk, di, h, k, i)
            slope = min(top / dx, alpha) if top > eps else 0.0
            du = gamma * dt * (alpha - slope) * v[k, i]
            u_new[k, i] = u[k, i] + du
            vs[k, i] = v[k, i] - du


@njit(cache=True, inline="always")
def _in_out(edges: np.ndarray, opn: np.ndarray, dk: np.ndarray, di: np.ndarray, half: int,
            k: int, i: int) -> tuple[float, float]:
    """``(inflow, outflow)`` of node ``(k, i)`` over its open segments."""
    m = opn[k, i]
    inflow = 0.0
    out = 0.0
    for e in range(half):
        if (m >> e) & 1:
            q = edges[e, k, i]
            out += max(q, 0.0)
            inflow += max(-q, 0.0)
        if (m >> (e + half)) & 1:
            q = edges[e, k - dk[e], i - di[e]]
            inflow += max(q, 0.0)
            out += max(-q, 0.0)
    return inflow, out


@njit(cache=True, parallel=True)
def step_conservative(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, opn: np.ndarray,
    dk: np.ndarray, di: np.ndarray, h: np.ndarray, dt: float, dx: float, alpha: float,
    beta: float, gamma: float, bound: float, u_new: np.ndarray, v_new: np.ndarray,
    vs: np.ndarray, edges: np.ndarray, row_out: np.ndarray,
) -> float:
    """One step of the mass-conserving 2-D variant: (8.1) at a finite rate, (8.2) in flux form.

    Deposition is :func:`deposit_rate`. On the new standing layer every active node sends
    ``q_d = dt*beta*r_d*min(g_d, alpha*dx)*v*/(h_d*dx**2)`` toward each of its steepest lower
    directions ``d`` (upwind flux at the speed ``beta*slope``; ``r_d = 1/m`` among the ``m``
    directions within ``eps`` of the largest reduced drop), a peak included. Then, if a node's
    new total ``u + v`` would rise above ``bound`` (the initial maximum of ``u + v`` when no
    source pours, Property 5.1; ``inf`` otherwise), all its inflows are scaled by one factor so
    that it reaches ``bound``, in Jacobi sweeps (each sweep's factors from the fluxes of the one
    before, kept in ``v_new`` meanwhile). Returns the outflow (what the sinks received, times
    ``dx**2``), or ``-1.0`` if the limiter did not settle in ``LIMITER_SWEEPS`` sweeps.
    """
    ny, nx = u.shape
    count = dk.shape[0]
    half = count // 2
    eps = 1e-9 * alpha * dx
    deposit_rate(u, v, kinds, opn, dk, di, h, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    cap = alpha * dx
    for k in prange(ny):  # a segment is written only by its sender: clear them all first
        for e in range(half):
            for i in range(nx):
                edges[e, k, i] = 0.0
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                continue
            top = _steepest(u_new, opn, dk, di, h, k, i)
            if top <= eps:
                continue  # no lower neighbour: nothing leaves
            cut = top - eps
            m = opn[k, i]
            uc = u_new[k, i]
            steep = 0
            for d in range(count):
                if (m >> d) & 1:
                    g = (uc - u_new[k + dk[d], i + di[d]]) / h[d]
                    if g > eps and g >= cut:
                        steep += 1
            base = c * vs[k, i] / steep
            for d in range(count):
                if (m >> d) & 1:
                    g = (uc - u_new[k + dk[d], i + di[d]]) / h[d]
                    if g > eps and g >= cut:
                        q = base * min(g, cap) / h[d]
                        if d < half:
                            edges[d, k, i] = q
                        else:
                            edges[d - half, k + dk[d], i + di[d]] = -q
    if bound < np.inf:
        slack = 1e-14 * bound
        settled = False
        for _sweep in range(LIMITER_SWEEPS):
            bad = 0
            for k in prange(ny):
                row_bad = 0
                for i in range(nx):
                    v_new[k, i] = 1.0  # theta, the factor of this node's inflows
                    if kinds[k, i] != ACTIVE:
                        continue
                    inflow, out = _in_out(edges, opn, dk, di, half, k, i)
                    if inflow <= 0.0:
                        continue
                    after = u_new[k, i] + vs[k, i] - out + inflow
                    if after > bound + slack:
                        v_new[k, i] = max(0.0, (bound - after + inflow) / inflow)
                        row_bad += 1
                bad += row_bad
            if bad == 0:
                settled = True
                break
            # scale every node's inflows by its factor (a segment has one receiver: no race)
            for k in prange(ny):
                for i in range(nx):
                    t = v_new[k, i]
                    if t < 1.0:
                        m = opn[k, i]
                        for e in range(half):
                            if (m >> e) & 1 and edges[e, k, i] < 0.0:
                                edges[e, k, i] *= t
                            if (m >> (e + half)) & 1:
                                kk, ii = k - dk[e], i - di[e]
                                if edges[e, kk, ii] > 0.0:
                                    edges[e, kk, ii] *= t
        if not settled:
            return -1.0
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                v_new[k, i] = 0.0
                continue
            inflow, out = _in_out(edges, opn, dk, di, half, k, i)
            v_new[k, i] = vs[k, i] - out + inflow + dt * f[k, i]
            m = opn[k, i]
            for d in range(count):
                if (m >> d) & 1 and kinds[k + dk[d], i + di[d]] == SINK:
                    if d < half:
                        out_row += max(edges[d, k, i], 0.0)
                    else:
                        out_row += max(-edges[d - half, k + dk[d], i + di[d]], 0.0)
        row_out[k] = out_row
    total_out = 0.0
    for k in range(ny):
        total_out += row_out[k]
    return total_out * dx * dx
