"""Compiled steps of the 1-D discrete models (4.1)-(4.2), over plain preallocated arrays.

Notation (Section 4): node ``i`` has a *lower* neighbour on a side when that neighbour's standing
layer is lower by more than ``eps = TIE_RTOL*alpha*dx``; the *drop* to a side is
``u_i - u_nb``, its slope ``drop/dx``. The splitting coefficients ``r`` share a node's outflow
among its steepest lower sides (1 for one, 1/2 for a tie).

Every kernel writes ``u_new``, ``v_new`` and a scratch ``vs`` (the intermediate rolling layer
``v_*``) and returns the mass that left over the table's edges during the step. No kernel
allocates.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from grainflow.kernels.constants import TIE_RTOL

__all__ = [
    "LIMITER_SWEEPS", "deposit", "deposit_rate", "edge_loss", "share", "step_conservative",
    "step_paper",
]

#: Sweeps of the conservative variant's inflow limiter before a step is declared invalid.
LIMITER_SWEEPS = 64


@njit(cache=True, inline="always")
def share(u: np.ndarray, j: int, to_right: bool, eps: float) -> float:
    """Splitting coefficient ``r`` of interior node ``j`` toward its right (or left) side."""
    n = u.shape[0] - 1
    if j <= 0 or j >= n:
        return 0.0
    drop_l = u[j] - u[j - 1]
    drop_r = u[j] - u[j + 1]
    mine, other = (drop_r, drop_l) if to_right else (drop_l, drop_r)
    if mine <= eps:
        return 0.0
    if other <= eps or mine > other + eps:
        return 1.0
    if mine < other - eps:
        return 0.0
    return 0.5


@njit(cache=True)
def deposit(
    u: np.ndarray,
    v: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    gamma: float,
    eps: float,
    u_new: np.ndarray,
    vs: np.ndarray,
) -> None:
    """Standing layer (4.1) and the intermediate rolling layer ``v_*``.

    A node with a lower neighbour keeps ``gamma*dt*(alpha - s)*v`` of its rolling layer, ``s``
    the steepest downward slope (the lines of (4.1) with one lower side, and the peak line with
    its splitting coefficients, reduce to this). A node with no lower neighbour (flat or cavity)
    converts its whole rolling layer, but only up to ``alpha*dx`` above its lowest neighbour;
    the rest stays in the rolling layer (the change that keeps (4.4), see docs/models.md).
    """
    n = u.shape[0] - 1
    u_new[0] = u[0]
    u_new[n] = u[n]
    vs[0] = 0.0
    vs[n] = 0.0
    for i in range(1, n):
        drop = max(u[i] - u[i - 1], u[i] - u[i + 1])
        if drop > eps:
            slope = min(drop / dx, alpha)
            du = gamma * dt * (alpha - slope) * v[i]
        else:
            cap = min(u[i - 1], u[i + 1]) + alpha * dx - u[i]
            du = min(v[i], max(cap, 0.0))
        u_new[i] = u[i] + du
        # v* as (4.2) defines it; a full conversion can leave -ulp(u) by round-off: none
        vs[i] = max(v[i] - (u_new[i] - u[i]), 0.0)


@njit(cache=True)
def deposit_rate(
    u: np.ndarray,
    v: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    gamma: float,
    eps: float,
    u_new: np.ndarray,
    vs: np.ndarray,
) -> None:
    """Standing layer of the conservative variant: (4.1) at a finite rate at every node.

    Every node keeps ``gamma*dt*(alpha - s)*v`` of its rolling layer, ``s`` the steepest
    downward slope, and ``s = 0`` at a node with no lower neighbour (flat or cavity): the
    deposit is continuous in the slopes, and what stops at a cavity joins the standing layer
    at the rate ``gamma*alpha`` instead of all at once (docs/models.md says why).
    """
    n = u.shape[0] - 1
    u_new[0] = u[0]
    u_new[n] = u[n]
    vs[0] = 0.0
    vs[n] = 0.0
    for i in range(1, n):
        drop = max(u[i] - u[i - 1], u[i] - u[i + 1])
        slope = min(drop / dx, alpha) if drop > eps else 0.0
        du = gamma * dt * (alpha - slope) * v[i]
        u_new[i] = u[i] + du
        vs[i] = v[i] - du


@njit(cache=True)
def step_paper(
    u: np.ndarray,
    v: np.ndarray,
    f: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    beta: float,
    gamma: float,
    u_new: np.ndarray,
    v_new: np.ndarray,
    vs: np.ndarray,
) -> float:
    """One step of the paper's model (4.1)-(4.2), advective form.

    (4.2): ``v_i <- v*_i + dt*beta*F`` with ``F`` the sum, over neighbours higher than ``i`` in
    the new standing layer, of ``r_nb * |u_x| * (v*_nb - v*_i)/dx`` (upwind), and
    ``v_i <- 0`` at a peak (no higher, some lower neighbour: all matter leaves). The source adds
    ``dt*f``. Returns the outflow: what the nodes next to the edges lose toward them
    (:func:`edge_loss`).
    """
    n = u.shape[0] - 1
    eps = TIE_RTOL * alpha * dx
    deposit(u, v, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    for i in range(1, n):
        up_l = u_new[i - 1] - u_new[i]
        up_r = u_new[i + 1] - u_new[i]
        if up_l <= eps and up_r <= eps:
            if up_l < -eps or up_r < -eps:
                out = 0.0  # Fig. 7(c): a peak, all the rolling matter leaves
            else:
                out = vs[i]  # flat: nothing arrives, nothing leaves
        else:
            flux = 0.0
            if up_l > eps:
                flux += share(u_new, i - 1, True, eps) * up_l * (vs[i - 1] - vs[i])
            if up_r > eps:
                flux += share(u_new, i + 1, False, eps) * up_r * (vs[i + 1] - vs[i])
            out = vs[i] + c * flux
        v_new[i] = out + dt * f[i]
    v_new[0] = 0.0
    v_new[n] = 0.0
    return (edge_loss(u_new, vs, 1, c, eps) + edge_loss(u_new, vs, n - 1, c, eps)) * dx


@njit(cache=True, inline="always")
def edge_loss(u_new: np.ndarray, vs: np.ndarray, i: int, c: float, eps: float) -> float:
    """What node ``i`` next to an edge loses toward that edge by (4.2), in height units.

    The edge node must be lower. At a peak, (4.2) empties the node: its share ``r`` toward the
    edge leaves. Otherwise the node loses ``c*r_up*|u_x|*v*_i`` through the upwind term of its
    higher neighbour on the other side (the advective form moves matter at the speed of the
    slope above the node), and that matter goes down toward the edge.
    """
    n = u_new.shape[0] - 1
    edge, inner = (0, 2) if i == 1 else (n, n - 2)
    if u_new[i] - u_new[edge] <= eps:
        return 0.0
    rise = u_new[inner] - u_new[i]
    if rise <= eps:  # a peak: all leaves, the edge's share of it over the edge
        return share(u_new, i, edge > i, eps) * vs[i]
    return c * share(u_new, inner, inner < i, eps) * rise * vs[i]


@njit(cache=True)
def step_conservative(
    u: np.ndarray,
    v: np.ndarray,
    f: np.ndarray,
    dt: float,
    dx: float,
    alpha: float,
    beta: float,
    gamma: float,
    bound: float,
    u_new: np.ndarray,
    v_new: np.ndarray,
    vs: np.ndarray,
    q_left: np.ndarray,
    q_right: np.ndarray,
) -> float:
    """One step of the mass-conserving variant: (4.1) at a finite rate, (4.2) in flux form.

    Deposition is :func:`deposit_rate`. Each interior node sends
    ``dt*beta*r*min(drop, alpha*dx)/dx*v*_i/dx`` of height to each of its steepest lower sides
    (upwind flux, at the speed ``beta*slope``), a peak included. Then, if a node's new total
    ``u + v`` would rise above ``bound`` (the initial maximum of ``u + v`` when no source pours,
    Property 5.1; ``inf`` otherwise), its inflows are scaled down so that it reaches ``bound``
    exactly. The limiter sweeps alternate direction (Gauss-Seidel), so that a chain of nodes at
    the bound settles in a few sweeps whichever way it flows; the order is fixed, so the result is
    deterministic. Returns the outflow, or ``-1.0`` if the limiter did not settle.
    """
    n = u.shape[0] - 1
    eps = TIE_RTOL * alpha * dx
    deposit_rate(u, v, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    cap = alpha * dx
    q_left[0] = 0.0
    q_right[0] = 0.0
    q_left[n] = 0.0
    q_right[n] = 0.0
    for i in range(1, n):
        r_l = share(u_new, i, False, eps)
        r_r = share(u_new, i, True, eps)
        q_left[i] = c * r_l * min(u_new[i] - u_new[i - 1], cap) * vs[i] if r_l > 0.0 else 0.0
        q_right[i] = c * r_r * min(u_new[i] - u_new[i + 1], cap) * vs[i] if r_r > 0.0 else 0.0
    if bound < np.inf:
        settled = False
        slack = 1e-14 * bound
        for sweep in range(LIMITER_SWEEPS):
            settled = True
            for k in range(1, n):
                i = k if sweep % 2 == 0 else n - k
                inflow = q_right[i - 1] + q_left[i + 1]
                if inflow <= 0.0:
                    continue
                after = u_new[i] + vs[i] - q_left[i] - q_right[i] + inflow
                if after > bound + slack:
                    theta = max(0.0, (bound - after + inflow) / inflow)
                    q_right[i - 1] *= theta
                    q_left[i + 1] *= theta
                    settled = False
            if settled:
                break
        if not settled:
            return -1.0
    for i in range(1, n):
        v_new[i] = vs[i] - q_left[i] - q_right[i] + q_right[i - 1] + q_left[i + 1] + dt * f[i]
    v_new[0] = 0.0
    v_new[n] = 0.0
    return (q_left[1] + q_right[n - 1]) * dx
