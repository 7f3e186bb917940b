"""Compiled transport rates of the discrete models, for their state-based stable step.

The transport of both discrete variants is decided by the slopes of the *new* standing layer
``u_new`` (after deposition). For a node ``i`` the kernels compute, in height units:

``S_i = sum_{higher nb} r_nb * rise_nb``, the speed of the paper variant's upwind update (4.2)/
(8.2) ``v_i <- (1 - c*S_i)*v*_i + c*sum r_nb*rise_nb*v*_nb`` (``c = dt*beta/dx**2``), a convex
combination iff ``c*S_i <= 1``; taken over the nodes that carry rolling matter and their
receivers (a node with a higher neighbour that carries some). (The conservative variant needs
no rate of its state: its worst case is one critical neighbour.)

The kernels take two estimates ``ua``, ``ub`` of the new standing layer (in 2-D made in one pass
by :func:`estimates_2d`), the deposit with the
shortest and with the longest step considered. Every height of the new layer lies between the
two (a deposit grows linearly with ``dt``), and so does every rise and drop; the switches (which
neighbour is higher, which lower sides are the steepest) change at most once in between. So each
neighbour counts if it is higher in either estimate, with the larger of its two rises and the
larger of its two shares. Each rise is clipped at ``alpha*dx``, the most an
accepted step can leave (Property 5.2), so the rates never exceed the worst-case ones of Remark
4.1. ``v`` is the rolling layer at the start of the step (``v* <= v``, so ``v > 0`` marks every
node that can carry matter). The result is the largest rate over the nodes. No kernel
allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import TIE_RTOL
from grainflow.kernels.discrete1d import share
from grainflow.kernels.discrete2d import ACTIVE, WALL, deposited, shares

__all__ = ["estimates_2d", "rate_paper_1d", "rate_paper_2d"]


@njit(cache=True, inline="always")
def _speed_1d(
    ua: np.ndarray, ub: np.ndarray, v: np.ndarray, i: int, cap: float, eps: float
) -> float:
    """``sum r_nb*rise_nb`` over the higher neighbours of node ``i`` (0 if nothing moves)."""
    s = 0.0
    moving = v[i] > 0.0
    for nb in (i - 1, i + 1):
        rise = max(ua[nb] - ua[i], ub[nb] - ub[i])
        if rise > eps:
            r = max(share(ua, nb, nb < i, eps), share(ub, nb, nb < i, eps))
            s += r * min(rise, cap)
            moving = moving or v[nb] > 0.0
    return s if moving else 0.0


@njit(cache=True)
def rate_paper_1d(
    ua: np.ndarray, ub: np.ndarray, v: np.ndarray, dx: float, alpha: float
) -> float:
    """Largest ``S_i`` (height units) of the paper variant, 1-D."""
    n = ua.shape[0] - 1
    eps = TIE_RTOL * alpha * dx
    cap = alpha * dx
    top = 0.0
    for i in range(1, n):
        top = max(top, _speed_1d(ua, ub, v, i, cap, eps))
    return top


@njit(cache=True, inline="always")
def _estimates_row(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, k: int, dt: float,
                   dx: float, alpha: float, gamma: float, eps: float, ua: np.ndarray,
                   ub: np.ndarray, walls: bool) -> None:
    """:func:`estimates_2d` at the inner nodes of inner row ``k``, every node worked out, then
    what it does kept: nothing to deposit where still, ``u + du = u`` (but for the sign of a
    zero, which no rise or drop of the rate can tell). Inlined into the parallel loop's body
    with ``walls`` a constant, so that a row compiles to vector instructions."""
    for i in range(1, u.shape[1] - 1):
        du_a, still = deposited(u, v, kinds, k, i, 0.0, dx, alpha, gamma, eps, walls)
        du_b, _ = deposited(u, v, kinds, k, i, dt, dx, alpha, gamma, eps, walls)
        c = u[k, i]
        ua[k, i] = c if still else c + du_a
        ub[k, i] = c if still else c + du_b


@njit(cache=True, parallel=True)
def estimates_2d(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
                 alpha: float, gamma: float, eps: float, ua: np.ndarray, ub: np.ndarray,
                 walls: bool) -> None:
    """The two estimates of the new standing layer in one pass: the deposit (8.1) of
    :func:`grainflow.kernels.discrete2d.deposit` with ``dt -> 0`` into ``ua`` (what stays of it
    are the conversions at cavities and flat nodes) and with ``dt`` into ``ub``, the same
    arithmetic."""
    ny, nx = u.shape
    for k in prange(ny):
        step = 1  # the border rows: every node a sink or a wall
        if 0 < k < ny - 1:
            if walls:  # a constant in each call: no branch left in the row
                _estimates_row(u, v, kinds, k, dt, dx, alpha, gamma, eps, ua, ub, True)
            else:
                _estimates_row(u, v, kinds, k, dt, dx, alpha, gamma, eps, ua, ub, False)
            step = max(nx - 1, 1)  # the first and the last node: sinks or walls
        for i in range(0, nx, step):
            ua[k, i] = u[k, i]
            ub[k, i] = u[k, i]


@njit(cache=True, inline="always")
def _inflow_2d(
    ua: np.ndarray, ub: np.ndarray, kinds: np.ndarray, k: int, i: int, kk: int, ii: int,
    back: int, cap: float, eps: float, walls: bool,
) -> float:
    """``r*rise`` of neighbour ``(kk, ii)`` toward ``(k, i)`` (its direction ``back``), or -1
    when it is not higher (or a wall)."""
    if walls and kinds[kk, ii] == WALL:
        return -1.0
    rise = max(ua[kk, ii] - ua[k, i], ub[kk, ii] - ub[k, i])
    if rise <= eps:
        return -1.0
    r = max(shares(ua, kinds, kk, ii, eps, walls)[back],
            shares(ub, kinds, kk, ii, eps, walls)[back])
    return r * min(rise, cap)


@njit(cache=True, inline="always")
def _speed_2d(
    ua: np.ndarray, ub: np.ndarray, v: np.ndarray, kinds: np.ndarray, k: int, i: int,
    cap: float, eps: float, walls: bool,
) -> float:
    """``sum r_nb*rise_nb`` over the higher (non-wall) neighbours of ``(k, i)``, a node where
    or toward which something rolls."""
    # each neighbour's share toward (k, i): W gives its E (1), E its W (0), S its N (3), N its S
    w = _inflow_2d(ua, ub, kinds, k, i, k, i - 1, 1, cap, eps, walls)
    e = _inflow_2d(ua, ub, kinds, k, i, k, i + 1, 0, cap, eps, walls)
    s = _inflow_2d(ua, ub, kinds, k, i, k - 1, i, 3, cap, eps, walls)
    n = _inflow_2d(ua, ub, kinds, k, i, k + 1, i, 2, cap, eps, walls)
    moving = (v[k, i] > 0.0 or (w >= 0.0 and v[k, i - 1] > 0.0)
              or (e >= 0.0 and v[k, i + 1] > 0.0) or (s >= 0.0 and v[k - 1, i] > 0.0)
              or (n >= 0.0 and v[k + 1, i] > 0.0))
    if not moving:
        return 0.0
    return max(w, 0.0) + max(e, 0.0) + max(s, 0.0) + max(n, 0.0)


@njit(cache=True, inline="always")
def _rise_2d(ua: np.ndarray, ub: np.ndarray, kinds: np.ndarray, k: int, i: int, kk: int,
             ii: int, cap: float, eps: float, walls: bool) -> float:
    """``min(rise, cap)`` of neighbour ``(kk, ii)`` over ``(k, i)``, 0 when it is not higher
    (or a wall): what :func:`_inflow_2d` gives with a share of 1."""
    if walls and kinds[kk, ii] == WALL:
        return 0.0
    rise = max(ua[kk, ii] - ua[k, i], ub[kk, ii] - ub[k, i])
    return min(rise, cap) if rise > eps else 0.0


@njit(cache=True, inline="always")
def _speed_bound_2d(ua: np.ndarray, ub: np.ndarray, kinds: np.ndarray, k: int, i: int,
                    cap: float, eps: float, walls: bool) -> float:
    """An upper bound of :func:`_speed_2d` at ``(k, i)`` without the shares: each term is
    ``r*x`` with the share ``r <= 1`` there and ``x`` here, so, summed in the same order
    and rounded the same way, never smaller."""
    return (_rise_2d(ua, ub, kinds, k, i, k, i - 1, cap, eps, walls)
            + _rise_2d(ua, ub, kinds, k, i, k, i + 1, cap, eps, walls)
            + _rise_2d(ua, ub, kinds, k, i, k - 1, i, cap, eps, walls)
            + _rise_2d(ua, ub, kinds, k, i, k + 1, i, cap, eps, walls))


@njit(cache=True, parallel=True)
def rate_paper_2d(
    ua: np.ndarray, ub: np.ndarray, v: np.ndarray, kinds: np.ndarray, dx: float, alpha: float,
    rows: np.ndarray, walls: bool,
) -> float:
    """Largest ``S`` (height units) of the paper variant, 2-D.

    ``rows`` (length ``ny``) is scratch for the per-row maxima; ``walls``: whether the table
    has any.
    """
    ny, nx = ua.shape
    eps = TIE_RTOL * alpha * dx
    cap = alpha * dx
    for k in prange(ny):
        top = 0.0
        for i in range(nx):
            # the shares are worked out only where the bound without them could raise the
            # row's maximum: the maximum is the same, to the last bit
            if kinds[k, i] != ACTIVE or (
                    v[k, i] <= 0.0 and v[k, i - 1] <= 0.0 and v[k, i + 1] <= 0.0
                    and v[k - 1, i] <= 0.0 and v[k + 1, i] <= 0.0):
                continue  # nothing rolls here or toward here: no rate
            if _speed_bound_2d(ua, ub, kinds, k, i, cap, eps, walls) > top:
                top = max(top, _speed_2d(ua, ub, v, kinds, k, i, cap, eps, walls))
        rows[k] = top
    return rows.max() if ny else 0.0
