"""Compiled step of the paper's 2-D model (8.1)-(8.2) on a stencil of 8 or 16 directions.

The four-direction model of Section 8 is :mod:`grainflow.kernels.discrete2d`; these kernels
extend it to the stencils of :mod:`grainflow.kernels.stencil` with the same rules, each
direction ``d`` of length ``h_d*dx`` with its own slope ``drop_d/(h_d*dx)`` (the notation of
:mod:`grainflow.kernels.conservative2d`: reduced drops ``g_d = drop_d/h_d``, a neighbour is lower
when ``g_d > eps``). With ``h_d = 1`` for every direction they reduce to the four-direction
kernels. Every pass is a loop over rows in parallel; no kernel allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK

__all__ = ["deposit", "rate_paper", "share_toward", "shares", "step_paper"]


@njit(cache=True, parallel=True)
def shares(u: np.ndarray, kinds: np.ndarray, opn: np.ndarray, dk: np.ndarray, di: np.ndarray,
           h: np.ndarray, eps: float, mask: np.ndarray, share: np.ndarray) -> None:
    """The splitting coefficients of every node: ``mask`` has the bits of its steepest lower
    directions (those within ``eps`` of its largest reduced drop), ``share`` is ``1/m`` for
    ``m`` of them (0 and no bits at a node with no lower neighbour, or off the table)."""
    ny, nx = u.shape
    for k in prange(ny):
        for i in range(nx):
            mask[k, i] = 0
            share[k, i] = 0.0
            if kinds[k, i] != ACTIVE:
                continue
            m = opn[k, i]
            c = u[k, i]
            top = -np.inf
            for d in range(dk.shape[0]):
                if (m >> d) & 1:
                    top = max(top, (c - u[k + dk[d], i + di[d]]) / h[d])
            if top <= eps:
                continue
            bits = 0
            count = 0
            for d in range(dk.shape[0]):
                if (m >> d) & 1:
                    g = (c - u[k + dk[d], i + di[d]]) / h[d]
                    if g > eps and g >= top - eps:
                        bits |= 1 << d
                        count += 1
            mask[k, i] = bits
            share[k, i] = 1.0 / count


@njit(cache=True, inline="always")
def share_toward(mask: np.ndarray, share: np.ndarray, k: int, i: int, d: int) -> float:
    """Splitting coefficient of node ``(k, i)`` toward its direction ``d`` (see :func:`shares`)."""
    return share[k, i] if (mask[k, i] >> d) & 1 else 0.0


@njit(cache=True, parallel=True)
def deposit(
    u: np.ndarray, v: np.ndarray, kinds: np.ndarray, opn: np.ndarray, dk: np.ndarray,
    di: np.ndarray, h: np.ndarray, dt: float, dx: float, alpha: float, gamma: float,
    eps: float, u_new: np.ndarray, vs: np.ndarray,
) -> None:
    """Standing layer (8.1) and ``v_*`` on the stencil: ``gamma*dt*(alpha - s)*v`` at a node
    with a lower neighbour (``s`` its steepest slope), full conversion at a flat node or a
    cavity, but never above ``alpha*h_d*dx`` over its neighbour in any direction ``d``."""
    ny, nx = u.shape
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                u_new[k, i] = u[k, i]
                vs[k, i] = 0.0
                continue
            m = opn[k, i]
            c = u[k, i]
            top = -np.inf
            ceiling = np.inf  # the highest the node may stand: min_d (u_d + alpha*h_d*dx)
            for d in range(dk.shape[0]):
                if (m >> d) & 1:
                    nb = u[k + dk[d], i + di[d]]
                    top = max(top, (c - nb) / h[d])
                    ceiling = min(ceiling, nb + alpha * h[d] * dx)
            vi = v[k, i]
            if top > eps:
                slope = min(top / dx, alpha)
                du = gamma * dt * (alpha - slope) * vi
            else:
                du = min(vi, max(ceiling - c, 0.0))
            u_new[k, i] = c + du
            vs[k, i] = vi - (u_new[k, i] - c)


@njit(cache=True, parallel=True)
def step_paper(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, opn: np.ndarray,
    dk: np.ndarray, di: np.ndarray, h: np.ndarray, dt: float, dx: float, alpha: float,
    beta: float, gamma: float, u_new: np.ndarray, v_new: np.ndarray, vs: np.ndarray,
    row_out: np.ndarray, mask: np.ndarray, share: np.ndarray,
) -> float:
    """One step of the paper's model (8.1)-(8.2), advective form, on the stencil.

    (8.2): ``v <- v* + dt*beta*sum_d r_d*(rise_d/(h_d*dx))*(v*_d - v*)/(h_d*dx)`` over the
    neighbours higher than the node in the new standing layer, ``r_d`` the share of the
    neighbour's outflow that goes toward the node (upwind); ``v <- 0`` at a peak; a flat node
    keeps ``v*``. The source adds ``dt*f``. Returns the outflow: what each node next to sinks
    loses by (8.2), times its share toward the sinks, times the cell area. ``mask`` and
    ``share`` are scratch for the splitting coefficients of the new layer (:func:`shares`).
    """
    ny, nx = u.shape
    count = dk.shape[0]
    half = count // 2
    eps = 1e-9 * alpha * dx
    deposit(u, v, kinds, opn, dk, di, h, dt, dx, alpha, gamma, eps, u_new, vs)
    shares(u_new, kinds, opn, dk, di, h, eps, mask, share)
    c = dt * beta / (dx * dx)
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                v_new[k, i] = 0.0
                continue
            m = opn[k, i]
            uc = u_new[k, i]
            vc = vs[k, i]
            higher = False
            lower = False
            flux = 0.0
            speed = 0.0  # sum of r_d * rise_d / h_d**2 over the higher neighbours
            to_sink = False
            for d in range(count):
                if not (m >> d) & 1:
                    continue
                kk, ii = k + dk[d], i + di[d]
                g = (u_new[kk, ii] - uc) / h[d]
                if kinds[kk, ii] == SINK:
                    to_sink = True
                if g > eps:
                    higher = True
                    back = d + half if d < half else d - half  # from the neighbour to here
                    r_in = share_toward(mask, share, kk, ii, back) * (g / h[d])
                    flux += r_in * (vs[kk, ii] - vc)
                    speed += r_in
                elif g < -eps:
                    lower = True
            if not higher:
                res = 0.0 if lower else vc  # Fig. 7(c): a peak loses all; a flat node keeps
                loss = vc - res
            else:
                res = vc + c * flux
                loss = c * speed * vc
            v_new[k, i] = res + dt * f[k, i]
            if to_sink:
                r = 0.0
                for d in range(count):
                    if (m >> d) & 1 and kinds[k + dk[d], i + di[d]] == SINK:
                        r += share_toward(mask, share, k, i, d)
                out_row += r * loss
        row_out[k] = out_row
    total = 0.0
    for k in range(ny):
        total += row_out[k]
    return total * dx * dx


@njit(cache=True, parallel=True)
def rate_paper(
    ua: np.ndarray, ub: np.ndarray, v: np.ndarray, kinds: np.ndarray, opn: np.ndarray,
    dk: np.ndarray, di: np.ndarray, h: np.ndarray, dx: float, alpha: float, rows: np.ndarray,
    mask_a: np.ndarray, share_a: np.ndarray, mask_b: np.ndarray, share_b: np.ndarray,
) -> float:
    """Largest ``S = sum_d r_d*min(rise_d, alpha*h_d*dx)/h_d**2`` (height units) of the paper
    variant on the stencil, over the nodes that carry rolling matter or receive it; on the two
    estimates ``ua``, ``ub`` of the new standing layer as :mod:`grainflow.kernels.rates` does
    (each neighbour counts if it is higher in either, with the larger rise and share).
    ``dt <= dx**2/(beta*S)`` makes (8.2) a convex combination. ``rows`` is per-row scratch,
    the masks and shares scratch for the splitting coefficients of each estimate."""
    ny, nx = ua.shape
    count = dk.shape[0]
    half = count // 2
    eps = 1e-9 * alpha * dx
    shares(ua, kinds, opn, dk, di, h, eps, mask_a, share_a)
    shares(ub, kinds, opn, dk, di, h, eps, mask_b, share_b)
    for k in prange(ny):
        top = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                continue
            m = opn[k, i]
            moving = v[k, i] > 0.0
            s = 0.0
            for d in range(count):
                if not (m >> d) & 1:
                    continue
                kk, ii = k + dk[d], i + di[d]
                ga = (ua[kk, ii] - ua[k, i]) / h[d]
                gb = (ub[kk, ii] - ub[k, i]) / h[d]
                g = max(ga, gb)
                if g > eps:
                    back = d + half if d < half else d - half
                    r = max(share_toward(mask_a, share_a, kk, ii, back),
                            share_toward(mask_b, share_b, kk, ii, back))
                    s += r * min(g, alpha * dx) / h[d]
                    moving = moving or v[kk, ii] > 0.0
            if moving:
                top = max(top, s)
        rows[k] = top
    return rows.max() if ny else 0.0
