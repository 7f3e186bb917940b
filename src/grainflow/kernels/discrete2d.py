"""Compiled steps of the 2-D discrete models (8.1)-(8.2), over plain preallocated arrays.

Arrays are indexed ``[k, i]`` (row ``k`` along y, column ``i`` along x). ``kinds`` marks every
node as a sink (0: off the table or on its border, holds nothing, what reaches it is outflow),
active (1: on the table) or a wall (2: holds matter back). Only active nodes are updated; they
never lie on the outer border, so their four neighbours always exist.

Notation (Section 8): the four axis directions are west ``(k, i-1)``, east ``(k, i+1)``, south
``(k-1, i)`` and north ``(k+1, i)``. The *drop* toward a direction is ``u_node - u_nb``; a
direction toward a wall is ignored (a wall is never lower, never higher, and gets no flux). A
neighbour is *lower* when its drop exceeds ``eps = TIE_RTOL*alpha*dx``. The splitting
coefficients ``r`` share a node's outflow equally among its steepest lower directions (those
within ``eps`` of the largest drop): 1, 1/2, 1/3 or 1/4, as in the example of Section 8.

Every pass is a loop over rows, run in parallel with ``prange``; a pass only reads what earlier
passes wrote, so the results do not depend on how rows are scheduled on threads. Sums over the
table (the outflow) are accumulated per row into a scratch array and added up in row order.
No kernel allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "LIMITER_SWEEPS",
    "deposit",
    "field_max",
    "shares",
    "step_conservative",
    "step_paper",
    "table_sum",
]

#: Sweeps of the conservative variant's inflow limiter before a step is declared invalid.
LIMITER_SWEEPS = 64

SINK, ACTIVE, WALL = 0, 1, 2
_NEG = -np.inf


@njit(cache=True, inline="always")
def _drops(u: np.ndarray, kinds: np.ndarray, k: int, i: int) -> tuple[float, float, float, float]:
    """Drops ``u[k, i] - u_nb`` toward west, east, south, north (``-inf`` toward a wall)."""
    c = u[k, i]
    dw = c - u[k, i - 1] if kinds[k, i - 1] != WALL else _NEG
    de = c - u[k, i + 1] if kinds[k, i + 1] != WALL else _NEG
    ds = c - u[k - 1, i] if kinds[k - 1, i] != WALL else _NEG
    dn = c - u[k + 1, i] if kinds[k + 1, i] != WALL else _NEG
    return dw, de, ds, dn


@njit(cache=True, inline="always")
def _higher(drop: float, eps: float) -> bool:
    """Whether a neighbour at this drop is higher (a wall, at ``-inf``, is not)."""
    return drop < -eps and drop > _NEG


@njit(cache=True, inline="always")
def shares(
    u: np.ndarray, kinds: np.ndarray, k: int, i: int, eps: float
) -> tuple[float, float, float, float]:
    """Splitting coefficients ``(r_w, r_e, r_s, r_n)`` of node ``(k, i)`` (zero if not active)."""
    if kinds[k, i] != ACTIVE:
        return 0.0, 0.0, 0.0, 0.0
    dw, de, ds, dn = _drops(u, kinds, k, i)
    top = max(max(dw, de), max(ds, dn))
    if top <= eps:
        return 0.0, 0.0, 0.0, 0.0
    cut = top - eps  # the steepest directions: lower, and within eps of the largest drop
    sw = 1.0 if dw > eps and dw >= cut else 0.0
    se = 1.0 if de > eps and de >= cut else 0.0
    ss = 1.0 if ds > eps and ds >= cut else 0.0
    sn = 1.0 if dn > eps and dn >= cut else 0.0
    share = 1.0 / (sw + se + ss + sn)
    return sw * share, se * share, ss * share, sn * share


@njit(cache=True, parallel=True)
def deposit(
    u: np.ndarray,
    v: np.ndarray,
    kinds: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    gamma: float,
    eps: float,
    u_new: np.ndarray,
    vs: np.ndarray,
) -> None:
    """Standing layer (8.1) and the intermediate rolling layer ``v_*``.

    (8.1) sums the directional increments of (4.1), each weighted by its splitting coefficient;
    since only the steepest directions have a nonzero coefficient and they share one slope
    ``s``, the sum is ``gamma*dt*(alpha - s)*v`` for a node with a lower neighbour. A node with
    none (flat or cavity) converts its whole rolling layer, but only up to ``alpha*dx`` above
    its lowest (non-wall) neighbour; the rest stays rolling (the rule that keeps (8.4)).
    """
    ny, nx = u.shape
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                u_new[k, i] = u[k, i]
                vs[k, i] = 0.0
                continue
            dw, de, ds, dn = _drops(u, kinds, k, i)
            drop = max(max(dw, de), max(ds, dn))
            vi = v[k, i]
            if drop > eps:
                slope = min(drop / dx, alpha)
                du = gamma * dt * (alpha - slope) * vi
            else:
                # lowest non-wall neighbour = u - largest drop (drop = -inf: walled in)
                cap = alpha * dx - drop if drop > _NEG else np.inf
                du = min(vi, max(cap, 0.0))
            u_new[k, i] = u[k, i] + du
            vs[k, i] = vi - du


@njit(cache=True, parallel=True)
def step_paper(
    u: np.ndarray,
    v: np.ndarray,
    f: np.ndarray,
    kinds: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    beta: float,
    gamma: float,
    u_new: np.ndarray,
    v_new: np.ndarray,
    vs: np.ndarray,
    row_out: np.ndarray,
) -> float:
    """One step of the paper's 2-D model (8.1)-(8.2), advective form.

    (8.2): ``v <- v* + dt*beta*(F_x + F_y)`` with ``F`` the sum, over the neighbours higher than
    the node in the new standing layer, of ``r_nb * (u_nb - u)/dx * (v*_nb - v*)/dx``, with
    ``r_nb`` the share of the neighbour's outflow that goes toward the node (upwind); ``v <- 0``
    at a peak (no higher, some lower neighbour: all matter leaves); a flat node keeps ``v*``.
    The source adds ``dt*f``. Returns the outflow: what each node next to sinks loses by (8.2)
    (all of ``v*`` at a peak, else ``dt*beta*sum(r_nb*rise)*v*/dx**2``), times its share
    toward the sinks, times the cell area.
    """
    ny, nx = u.shape
    eps = 1e-9 * alpha * dx
    deposit(u, v, kinds, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                v_new[k, i] = 0.0
                continue
            uc = u_new[k, i]
            vc = vs[k, i]
            # rises toward each neighbour in the new standing layer (walls: ignored)
            kw, ke, ks, kn = kinds[k, i - 1], kinds[k, i + 1], kinds[k - 1, i], kinds[k + 1, i]
            up_w = u_new[k, i - 1] - uc if kw != WALL else 0.0
            up_e = u_new[k, i + 1] - uc if ke != WALL else 0.0
            up_s = u_new[k - 1, i] - uc if ks != WALL else 0.0
            up_n = u_new[k + 1, i] - uc if kn != WALL else 0.0
            higher = up_w > eps or up_e > eps or up_s > eps or up_n > eps
            lower = up_w < -eps or up_e < -eps or up_s < -eps or up_n < -eps
            if not higher:
                res = 0.0 if lower else vc  # Fig. 7(c): a peak loses all; a flat node keeps
                loss = vc - res
            else:
                flux = 0.0
                speed = 0.0  # sum of r_nb * rise over the higher neighbours
                if up_w > eps:
                    r_in = shares(u_new, kinds, k, i - 1, eps)[1] * up_w
                    flux += r_in * (vs[k, i - 1] - vc)
                    speed += r_in
                if up_e > eps:
                    r_in = shares(u_new, kinds, k, i + 1, eps)[0] * up_e
                    flux += r_in * (vs[k, i + 1] - vc)
                    speed += r_in
                if up_s > eps:
                    r_in = shares(u_new, kinds, k - 1, i, eps)[3] * up_s
                    flux += r_in * (vs[k - 1, i] - vc)
                    speed += r_in
                if up_n > eps:
                    r_in = shares(u_new, kinds, k + 1, i, eps)[2] * up_n
                    flux += r_in * (vs[k + 1, i] - vc)
                    speed += r_in
                res = vc + c * flux
                loss = c * speed * vc
            v_new[k, i] = res + dt * f[k, i]
            if kw == SINK or ke == SINK or ks == SINK or kn == SINK:
                rw, re, rs, rn = shares(u_new, kinds, k, i, eps)
                r = 0.0
                if kw == SINK:
                    r += rw
                if ke == SINK:
                    r += re
                if ks == SINK:
                    r += rs
                if kn == SINK:
                    r += rn
                out_row += r * loss
        row_out[k] = out_row
    total = 0.0
    for k in range(ny):
        total += row_out[k]
    return total * dx * dx


@njit(cache=True, parallel=True)
def step_conservative(
    u: np.ndarray,
    v: np.ndarray,
    f: np.ndarray,
    kinds: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    beta: float,
    gamma: float,
    bound: float,
    u_new: np.ndarray,
    v_new: np.ndarray,
    vs: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    row_out: np.ndarray,
) -> float:
    """One step of the mass-conserving 2-D variant: (8.1) and (8.2) in flux form.

    Each active node sends ``q_d = dt*beta*r_d*(drop_d/dx)*v*/dx`` of height toward each of its
    steepest lower directions ``d`` (upwind flux), or ``q_d = r_d*v*`` at a peak. Matter only
    ever crosses a face from its higher node to its lower one, so one signed number per face
    holds it: ``fx[k, i]`` from ``(k, i)`` east to ``(k, i+1)`` (negative: westward),
    ``fy[k, i]`` from ``(k, i)`` north to ``(k+1, i)``. Then, as in 1-D, if a node's new total
    ``u + v`` would rise above ``bound`` (the initial maximum of ``u + v`` when no source pours,
    Property 5.1; ``inf`` otherwise), all its inflows are scaled by one factor so that it
    reaches ``bound``. The limiter runs in Jacobi sweeps (every factor of a sweep from the
    fluxes of the previous one; the factors are kept in ``v_new`` meanwhile), so the result
    does not depend on the threads. Returns the outflow (what the sinks received, times
    ``dx**2``), or ``-1.0`` if the limiter did not settle in ``LIMITER_SWEEPS`` sweeps.
    """
    ny, nx = u.shape
    eps = 1e-9 * alpha * dx
    deposit(u, v, kinds, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    for k in prange(ny):  # a node writes a south face only if it sends south: clear them first
        for i in range(nx):
            fy[k, i] = 0.0
    for k in prange(ny):
        for i in range(nx):
            fx[k, i] = 0.0  # the east face; the west one was written by the node before
            if kinds[k, i] != ACTIVE:
                continue
            rw, re, rs, rn = shares(u_new, kinds, k, i, eps)
            dw, de, ds, dn = _drops(u_new, kinds, k, i)
            vc = vs[k, i]
            # a peak (or flat node): no neighbour higher (a wall, drop -inf, is not higher)
            if not (_higher(dw, eps) or _higher(de, eps) or _higher(ds, eps)
                    or _higher(dn, eps)):
                qw, qe, qs, qn = rw * vc, re * vc, rs * vc, rn * vc
            else:
                qw = c * rw * dw * vc if rw > 0.0 else 0.0
                qe = c * re * de * vc if re > 0.0 else 0.0
                qs = c * rs * ds * vc if rs > 0.0 else 0.0
                qn = c * rn * dn * vc if rn > 0.0 else 0.0
            # a face has one sender (r > 0 only toward a lower node): no two writes meet
            if qw > 0.0:
                fx[k, i - 1] = -qw
            fx[k, i] = qe
            if qs > 0.0:
                fy[k - 1, i] = -qs
            if qn > 0.0:
                fy[k, i] = qn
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
                    inflow, out = _in_out(fx, fy, k, i)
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
            # scale every node's inflows by its factor (a face has one receiver: no race)
            for k in prange(ny):
                for i in range(nx):
                    t = v_new[k, i]
                    if t < 1.0:
                        if fx[k, i - 1] > 0.0:
                            fx[k, i - 1] *= t
                        if fx[k, i] < 0.0:
                            fx[k, i] *= t
                        if fy[k - 1, i] > 0.0:
                            fy[k - 1, i] *= t
                        if fy[k, i] < 0.0:
                            fy[k, i] *= t
        if not settled:
            return -1.0
    for k in prange(ny):
        out_row = 0.0
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                v_new[k, i] = 0.0
                continue
            inflow, out = _in_out(fx, fy, k, i)
            v_new[k, i] = vs[k, i] - out + inflow + dt * f[k, i]
            if kinds[k, i - 1] == SINK:
                out_row += max(-fx[k, i - 1], 0.0)
            if kinds[k, i + 1] == SINK:
                out_row += max(fx[k, i], 0.0)
            if kinds[k - 1, i] == SINK:
                out_row += max(-fy[k - 1, i], 0.0)
            if kinds[k + 1, i] == SINK:
                out_row += max(fy[k, i], 0.0)
        row_out[k] = out_row
    total_out = 0.0
    for k in range(ny):
        total_out += row_out[k]
    return total_out * dx * dx


@njit(cache=True, inline="always")
def _in_out(fx: np.ndarray, fy: np.ndarray, k: int, i: int) -> tuple[float, float]:
    """``(inflow, outflow)`` of node ``(k, i)`` over its faces, each summed W, E, S, N."""
    w, e, s, n = fx[k, i - 1], fx[k, i], fy[k - 1, i], fy[k, i]
    inflow = max(w, 0.0) + max(-e, 0.0) + max(s, 0.0) + max(-n, 0.0)
    out = max(-w, 0.0) + max(e, 0.0) + max(-s, 0.0) + max(n, 0.0)
    return inflow, out


@njit(cache=True)
def table_sum(a: np.ndarray, kinds: np.ndarray) -> float:
    """Sum of ``a`` over the nodes on the table, in row order (serial: the same for any
    thread count; no allocation, unlike a boolean-mask index)."""
    total = 0.0
    ny, nx = a.shape
    for k in range(ny):
        for i in range(nx):
            if kinds[k, i] == ACTIVE:
                total += a[k, i]
    return total


@njit(cache=True, parallel=True)
def field_max(a: np.ndarray, row_max: np.ndarray) -> float:
    """``max(a)`` of a 2-D field, rows in parallel (``row_max`` has one slot per row)."""
    ny, nx = a.shape
    for k in prange(ny):
        top = a[k, 0]
        for i in range(1, nx):
            top = max(top, a[k, i])
        row_max[k] = top
    top = row_max[0]
    for k in range(1, ny):
        top = max(top, row_max[k])
    return top
