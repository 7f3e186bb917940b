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

from grainflow.kernels import checks
from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL, WALL

__all__ = [
    "deposit",
    "field_max",
    "shares",
    "step_paper",
    "step_paper_checked",
    "table_sum",
]

_NEG = -np.inf


@njit(cache=True, inline="always")
def _drops(u: np.ndarray, kinds: np.ndarray, k: int, i: int,
           walls: bool) -> tuple[float, float, float, float]:
    """Drops ``u[k, i] - u_nb`` toward west, east, south, north (``-inf`` toward a wall; on a
    table without ``walls`` the kinds are not read). Every neighbour is read, then the walls
    chosen out, so that a row of nodes compiles to vector instructions."""
    c = u[k, i]
    dw = c - u[k, i - 1]
    de = c - u[k, i + 1]
    ds = c - u[k - 1, i]
    dn = c - u[k + 1, i]
    if not walls:
        return dw, de, ds, dn
    return (dw if kinds[k, i - 1] != WALL else _NEG, de if kinds[k, i + 1] != WALL else _NEG,
            ds if kinds[k - 1, i] != WALL else _NEG, dn if kinds[k + 1, i] != WALL else _NEG)


@njit(cache=True, inline="always")
def deposited(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, k: int, i: int, dt: float,
              dx: float, alpha: float, gamma: float, eps: float,
              walls: bool) -> tuple[float, bool]:
    """(8.1) at inner node ``(k, i)``: what a step ``dt`` deposits, and whether the node keeps
    its layers instead (``still``: it is not active, or ``v = 0``).

    With a lower neighbour (largest drop ``> eps``) the deposit is ``gamma*dt*(alpha - s)*v``,
    ``s`` the steepest slope; without (flat or cavity) all of ``v`` converts, but only up to
    ``alpha*dx`` above the lowest (non-wall) neighbour (a drop of ``-inf``: walled in). Both
    are worked out and one kept, with no branch, so that a row of nodes compiles to vector
    instructions.
    """
    dw, de, ds, dn = _drops(u, kinds, k, i, walls)
    drop = max(max(dw, de), max(ds, dn))
    vi = v[k, i]
    slope = min(drop / dx, alpha)
    cap = alpha * dx - drop if drop > _NEG else np.inf
    du = gamma * dt * (alpha - slope) * vi if drop > eps else min(vi, max(cap, 0.0))
    return du, (kinds[k, i] != ACTIVE) | (vi == 0.0)


@njit(cache=True, inline="always")
def _higher(drop: float, eps: float) -> bool:
    """Whether a neighbour at this drop is higher (a wall, at ``-inf``, is not)."""
    return drop < -eps and drop > _NEG


@njit(cache=True, inline="always")
def shares(
    u: np.ndarray, kinds: np.ndarray, k: int, i: int, eps: float, walls: bool
) -> tuple[float, float, float, float]:
    """Splitting coefficients ``(r_w, r_e, r_s, r_n)`` of node ``(k, i)`` (zero if not active)."""
    if kinds[k, i] != ACTIVE:
        return 0.0, 0.0, 0.0, 0.0
    dw, de, ds, dn = _drops(u, kinds, k, i, walls)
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


@njit(cache=True, inline="always")
def _deposit_row(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, k: int, dt: float,
                 dx: float, alpha: float, gamma: float, eps: float, u_new: np.ndarray,
                 vs: np.ndarray, walls: bool) -> tuple[int, int]:
    """:func:`deposit` at the inner nodes of inner row ``k``: every node worked out, then what
    it does kept (nothing to deposit where still: ``u + du = u``, ``v* = 0``, but for a zero's
    sign); the first and last node where ``v != 0`` (``nx, -1``: none). Inlined into the
    parallel loop's body, where the compiler knows that the arrays do not overlap, and called
    with ``walls`` a constant, so that a row compiles to vector instructions."""
    nx = u.shape[1]
    lo = nx
    hi = -1
    for i in range(1, nx - 1):
        du, still = deposited(u, v, kinds, k, i, dt, dx, alpha, gamma, eps, walls)
        c = u[k, i]
        vi = v[k, i]
        u_new[k, i] = c if still else c + du
        vs[k, i] = 0.0 if still else vi - du
        lo = min(lo, nx if vi == 0.0 else i)
        hi = max(hi, -1 if vi == 0.0 else i)
    return lo, hi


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
    span: np.ndarray,
    walls: bool,
) -> None:
    """Standing layer (8.1) and the intermediate rolling layer ``v_*``; the first and last node
    of each row where ``v != 0`` into ``span`` (``nx, -1``: none). ``walls``: whether the
    table has any (without, the kernels of this module do not read the kinds of neighbours).

    (8.1) sums the directional increments of (4.1), each weighted by its splitting coefficient;
    since only the steepest directions have a nonzero coefficient and they share one slope
    ``s``, the sum is ``gamma*dt*(alpha - s)*v`` for a node with a lower neighbour. A node with
    none (flat or cavity) converts its whole rolling layer, but only up to ``alpha*dx`` above
    its lowest (non-wall) neighbour; the rest stays rolling (the rule that keeps (8.4)).
    """
    ny, nx = u.shape
    for k in prange(ny):
        lo = nx
        hi = -1
        step = 1  # the border rows: every node a sink or a wall
        if 0 < k < ny - 1:
            # ``walls`` a constant in each call: no branch left in the row
            if walls:
                lo, hi = _deposit_row(u, v, kinds, k, dt, dx, alpha, gamma, eps, u_new, vs, True)
            else:
                lo, hi = _deposit_row(u, v, kinds, k, dt, dx, alpha, gamma, eps, u_new, vs,
                                      False)
            step = max(nx - 1, 1)  # the first and the last node: sinks or walls
        for i in range(0, nx, step):
            u_new[k, i] = u[k, i]
            vs[k, i] = 0.0
            if v[k, i] != 0.0:
                lo = min(lo, i)
                hi = max(hi, i)
        span[k, 0] = lo
        span[k, 1] = hi


@njit(cache=True, inline="always")
def reach(span: np.ndarray, k: int, rows: int, pad: int, nx: int) -> tuple[int, int]:
    """The nodes of row ``k`` within ``rows`` rows and ``pad`` columns of one where ``v != 0``
    (by the rows' spans of :func:`deposit`): ``(lo, hi)``, empty if ``lo > hi``."""
    ny = span.shape[0]
    lo = nx
    hi = -1
    for kk in range(max(k - rows, 0), min(k + rows, ny - 1) + 1):
        if span[kk, 1] >= 0:
            lo = min(lo, span[kk, 0])
            hi = max(hi, span[kk, 1])
    return max(lo - pad, 0), min(hi + pad, nx - 1)


@njit(cache=True, inline="always")
def _bits(um: np.ndarray, uc: np.ndarray, up: np.ndarray, km: np.ndarray, kc: np.ndarray,
          kp: np.ndarray, j: int, eps: float, walls: bool) -> np.uint8:
    """The splitting coefficients of the ``j``-th node of a stretch of a row as bits: W = 1,
    E = 2, S = 4, N = 8 for its steepest lower directions (those :func:`shares` gives
    ``1/m``), 0 with none or where the node is not active. Read through views of the rows
    about it (``uc``, ``kc`` start a node before the stretch, ``um``, ``up``, ``km``, ``kp`` at
    it), with no branch: every index is ``j`` plus a constant of at least 0."""
    c = uc[j + 1]
    dw = c - uc[j]
    de = c - uc[j + 2]
    ds = c - um[j]
    dn = c - up[j]
    if walls:
        dw = dw if kc[j] != WALL else _NEG
        de = de if kc[j + 2] != WALL else _NEG
        ds = ds if km[j] != WALL else _NEG
        dn = dn if kp[j] != WALL else _NEG
    top = max(max(dw, de), max(ds, dn))
    cut = top - eps
    m = ((1 if (dw > eps) & (dw >= cut) else 0) | (2 if (de > eps) & (de >= cut) else 0)
         | (4 if (ds > eps) & (ds >= cut) else 0) | (8 if (dn > eps) & (dn >= cut) else 0))
    return np.uint8(m if kc[j + 1] == ACTIVE else 0)


@njit(cache=True, parallel=True)
def _masks_near(u_new: np.ndarray, kinds: np.ndarray, eps: float, mask: np.ndarray,
                span: np.ndarray, walls: bool) -> None:
    """The splitting coefficients of the new layer as bits (:func:`_bits`) where the transport
    needs them: within two rows and columns of a node where ``v != 0`` (elsewhere they multiply
    ``v* = 0``).

    The inner nodes of a row are one stretch read through views, once with ``walls`` and once
    without as a constant, so that the compiler works on several nodes at once; the nodes on
    the table's border are never active and get no bits."""
    ny, nx = u_new.shape
    for k in prange(ny):
        lo, hi = reach(span, k, 2, 2, nx)
        if k == 0 or k == ny - 1:
            for i in range(lo, hi + 1):
                mask[k, i] = 0
            continue
        a = max(lo, 1)
        b = min(hi, nx - 2)
        if a <= b:
            um = u_new[k - 1, a:b + 1]
            uc = u_new[k, a - 1:b + 2]
            up = u_new[k + 1, a:b + 1]
            km = kinds[k - 1, a:b + 1]
            kc = kinds[k, a - 1:b + 2]
            kp = kinds[k + 1, a:b + 1]
            out = mask[k, a:b + 1]
            if walls:
                for j in range(b - a + 1):
                    out[j] = _bits(um, uc, up, km, kc, kp, j, eps, True)
            else:
                for j in range(b - a + 1):
                    out[j] = _bits(um, uc, up, km, kc, kp, j, eps, False)
        if lo == 0:
            mask[k, 0] = 0
        if hi == nx - 1:
            mask[k, nx - 1] = 0


#: ``1/m`` for a mask of ``m`` bits (the share of each of ``m`` steepest directions).
_SHARE = (0.0, 1.0, 1.0, 1.0 / 2.0, 1.0, 1.0 / 2.0, 1.0 / 2.0, 1.0 / 3.0, 1.0, 1.0 / 2.0,
          1.0 / 2.0, 1.0 / 3.0, 1.0 / 2.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 4.0)


@njit(cache=True, inline="always")
def _share(mask: np.ndarray, k: int, i: int, bit: int) -> float:
    """The share of node ``(k, i)`` toward the direction of ``bit`` (its value of
    :func:`shares`)."""
    m = mask[k, i]
    return _SHARE[m] if m & bit else 0.0


@njit(cache=True, inline="always")
def _transport(u_new: np.ndarray, vs: np.ndarray, f: np.ndarray, kinds: np.ndarray,
               mask: np.ndarray, k: int, i: int, c: float, eps: float,
               dt: float) -> tuple[float, float]:
    """(8.2) at node ``(k, i)``: its new rolling layer, and what it loses toward the sinks."""
    if kinds[k, i] != ACTIVE:
        return 0.0, 0.0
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
            r_in = _share(mask, k, i - 1, 2) * up_w
            flux += r_in * (vs[k, i - 1] - vc)
            speed += r_in
        if up_e > eps:
            r_in = _share(mask, k, i + 1, 1) * up_e
            flux += r_in * (vs[k, i + 1] - vc)
            speed += r_in
        if up_s > eps:
            r_in = _share(mask, k - 1, i, 8) * up_s
            flux += r_in * (vs[k - 1, i] - vc)
            speed += r_in
        if up_n > eps:
            r_in = _share(mask, k + 1, i, 4) * up_n
            flux += r_in * (vs[k + 1, i] - vc)
            speed += r_in
        res = vc + c * flux
        loss = c * speed * vc
    out = 0.0
    if kw == SINK or ke == SINK or ks == SINK or kn == SINK:
        r = 0.0
        if kw == SINK:
            r += _share(mask, k, i, 1)
        if ke == SINK:
            r += _share(mask, k, i, 2)
        if ks == SINK:
            r += _share(mask, k, i, 4)
        if kn == SINK:
            r += _share(mask, k, i, 8)
        out = r * loss
    return res + dt * f[k, i], out


@njit(cache=True, inline="always")
def _transport_near(u_new: np.ndarray, vs: np.ndarray, f: np.ndarray, kinds: np.ndarray,
                    mask: np.ndarray, k: int, i: int, c: float, eps: float, dt: float, lo: int,
                    hi: int) -> tuple[float, float]:
    """:func:`_transport` at nodes ``lo`` to ``hi`` of the row (those within a row and a column
    of one where ``v != 0``); elsewhere ``v* = 0`` at the node and its neighbours, so that all
    it gets is the source."""
    if lo <= i <= hi:
        return _transport(u_new, vs, f, kinds, mask, k, i, c, eps, dt)
    return (0.0 + dt * f[k, i] if kinds[k, i] == ACTIVE else 0.0), 0.0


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
    mask: np.ndarray,
    span: np.ndarray,
    walls: bool,
) -> float:
    """One step of the paper's 2-D model (8.1)-(8.2), advective form.

    (8.2): ``v <- v* + dt*beta*(F_x + F_y)`` with ``F`` the sum, over the neighbours higher than
    the node in the new standing layer, of ``r_nb * (u_nb - u)/dx * (v*_nb - v*)/dx``, with
    ``r_nb`` the share of the neighbour's outflow that goes toward the node (upwind); ``v <- 0``
    at a peak (no higher, some lower neighbour: all matter leaves); a flat node keeps ``v*``.
    The source adds ``dt*f``. Returns the outflow: what each node next to sinks loses by (8.2)
    (all of ``v*`` at a peak, else ``dt*beta*sum(r_nb*rise)*v*/dx**2``), times its share
    toward the sinks, times the cell area. ``mask`` (``uint8``) is scratch for the splitting
    coefficients of the new standing layer (:func:`_masks_near`, where they are needed),
    ``span`` (``int64``, ``(ny, 2)``) for the rows' spans of rolling matter; ``walls``: whether
    the table has any.
    """
    ny, nx = u.shape
    eps = TIE_RTOL * alpha * dx
    deposit(u, v, kinds, dt, dx, alpha, gamma, eps, u_new, vs, span, walls)
    _masks_near(u_new, kinds, eps, mask, span, walls)
    c = dt * beta / (dx * dx)
    for k in prange(ny):
        out_row = 0.0
        lo, hi = reach(span, k, 1, 1, nx)
        for i in range(nx):
            value, out = _transport_near(u_new, vs, f, kinds, mask, k, i, c, eps, dt, lo, hi)
            v_new[k, i] = value
            out_row += out
        row_out[k] = out_row
    total = 0.0
    for k in range(ny):
        total += row_out[k]
    return total * dx * dx


@njit(cache=True, parallel=True)
def step_paper_checked(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
    alpha: float, beta: float, gamma: float, u_new: np.ndarray, v_new: np.ndarray,
    vs: np.ndarray, row_out: np.ndarray, mask: np.ndarray, span: np.ndarray, walls: bool,
    max_bound: float, tol: float, enforce: int, info: np.ndarray,
) -> float:
    """:func:`step_paper` and the stepper's check (:func:`grainflow.kernels.checks.check_2d`)
    in one pass over the nodes: each node is checked as soon as its new rolling layer is made.
    Returns the outflow; the check's code is in ``info[6]``, the rest of ``info`` as the check
    fills it."""
    ny, nx = u.shape
    size = ny * nx
    eps = TIE_RTOL * alpha * dx
    deposit(u, v, kinds, dt, dx, alpha, gamma, eps, u_new, vs, span, walls)
    _masks_near(u_new, kinds, eps, mask, span, walls)
    c = dt * beta / (dx * dx)
    slope_bound = alpha * (1.0 + TIE_RTOL) * dx
    du_max = 0.0
    dv_max = 0.0
    top = 0.0
    vmax = 0.0
    first_nonfinite = size
    first_bad = size
    for k in prange(ny):
        out_row = 0.0
        finite = 0.0  # stays 0 unless a value of the row is NaN or infinite
        broken = False
        lo, hi = reach(span, k, 1, 1, nx)
        for i in range(nx):
            vn, out = _transport_near(u_new, vs, f, kinds, mask, k, i, c, eps, dt, lo, hi)
            out_row += out
            un = u_new[k, i]
            finite += (un - un) + (vn - vn)
            if vn < 0.0 and vn >= -tol:
                vn = 0.0
            v_new[k, i] = vn
            du_max = max(du_max, abs(un - u[k, i]))
            dv_max = max(dv_max, abs(vn - v[k, i]))
            top = max(top, un + vn)
            vmax = max(vmax, vn)
            broken |= checks.breaks_2d(u, u_new, kinds, k, i, un, vn, slope_bound, max_bound,
                                       tol, enforce)
        if broken or finite != 0.0:
            nonfinite, bad = checks.first_in_row(u, u_new, v_new, kinds, k, slope_bound,
                                                 max_bound, tol, enforce, dx)
            first_nonfinite = min(first_nonfinite, nonfinite)
            first_bad = min(first_bad, bad)
        row_out[k] = out_row
    info[6] = checks.report_2d(u, u_new, v_new, kinds, first_nonfinite, first_bad, du_max,
                               dv_max, top, vmax, slope_bound, max_bound, tol, enforce, dx,
                               info)
    total = 0.0
    for k in range(ny):
        total += row_out[k]
    return total * dx * dx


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
