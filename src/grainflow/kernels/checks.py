"""Compiled check of one tentative step against the properties of Section 5.

The stepper calls :func:`check_1d` (:func:`check_2d` on a 2-D table) on every tentative step.
It returns a code (0 when the step is valid) and fills ``info`` with
``[node, value, max |du|, max |dv|, max(u+v), max v]`` (in 1-D, ``max(u+v)`` only when
Property 5.1 is enforced, 0 otherwise). Round-off negatives of the rolling layer (above
``-tol``) are set to zero in place.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import TIE_RTOL, WALL

__all__ = [
    "MAX_HEIGHT",
    "MESSAGES",
    "NEGATIVE",
    "NONFINITE",
    "OK",
    "SLOPE",
    "U_DECREASED",
    "check_1d",
    "check_2d",
    "check_2d_kernel",
]

OK, NONFINITE, NEGATIVE, U_DECREASED, SLOPE, MAX_HEIGHT = 0, 1, 2, 3, 4, 5
MESSAGES = {
    NONFINITE: "a layer became NaN or infinite",
    NEGATIVE: "a layer became negative (Property 5.3)",
    U_DECREASED: "the standing layer decreased (Property 5.4)",
    SLOPE: "a slope of u exceeded alpha (Property 5.2)",
    MAX_HEIGHT: "max(u+v) rose above its initial maximum (Property 5.1)",
}

#: Bits of the ``enforce`` argument.
ENFORCE_NONNEG, ENFORCE_MONOTONE, ENFORCE_SLOPE, ENFORCE_MAX = 1, 2, 4, 8


@njit(cache=True)
def check_1d(
    u: np.ndarray,
    v: np.ndarray,
    u_new: np.ndarray,
    v_new: np.ndarray,
    dx: float,
    alpha: float,
    max_bound: float,
    tol: float,
    enforce: int,
    info: np.ndarray,
) -> int:
    """Check a tentative 1-D step; see the module docstring.

    One pass of reductions decides; only a step that fails is walked again
    (:func:`_locate_1d`) to name the first node and property that fail.
    """
    n = u.shape[0]
    du_max = 0.0
    dv_max = 0.0
    top = 0.0
    vmax = 0.0
    low = 0.0  # min(u_new, v_new)
    drop = -np.inf  # max((u - tol) - u_new): > 0 where u decreased
    step = 0.0  # max |u_new[i] - u_new[i-1]|
    finite = 0.0  # stays 0 unless a value is NaN or infinite
    prev = u_new[0]
    for i in range(n):
        un = u_new[i]
        vn = v_new[i]
        finite += (un - un) + (vn - vn)
        if vn < 0.0 and vn >= -tol:
            vn = 0.0
            v_new[i] = 0.0
        du_max = max(du_max, abs(un - u[i]))
        dv_max = max(dv_max, abs(vn - v[i]))
        vmax = max(vmax, vn)
        low = min(low, min(un, vn))
        drop = max(drop, (u[i] - tol) - un)
        step = max(step, abs(un - prev))
        prev = un
    if enforce & ENFORCE_MAX:  # a pass of its own: most steps do not need it
        for i in range(n):
            top = max(top, u_new[i] + v_new[i])
    info[0] = -1
    info[1] = 0.0
    info[2] = du_max
    info[3] = dv_max
    info[4] = top
    info[5] = vmax
    bad = not finite == 0.0
    bad |= bool(enforce & ENFORCE_NONNEG) and low < -tol
    bad |= bool(enforce & ENFORCE_MONOTONE) and drop > 0.0
    bad |= bool(enforce & ENFORCE_MAX) and top > max_bound + tol
    bad |= bool(enforce & ENFORCE_SLOPE) and step > alpha * (1.0 + TIE_RTOL) * dx + tol
    if not bad:
        return OK
    return _locate_1d(u, u_new, v_new, dx, alpha, max_bound, tol, enforce, info)


@njit(cache=True)
def _locate_1d(
    u: np.ndarray,
    u_new: np.ndarray,
    v_new: np.ndarray,
    dx: float,
    alpha: float,
    max_bound: float,
    tol: float,
    enforce: int,
    info: np.ndarray,
) -> int:
    """The first node of a failed 1-D step and what it breaks, into ``info[0:2]``."""
    slope_bound = alpha * (1.0 + TIE_RTOL) * dx
    for i in range(u.shape[0]):
        un = u_new[i]
        vn = v_new[i]
        if not (np.isfinite(un) and np.isfinite(vn)):
            info[0] = i
            info[1] = un if not np.isfinite(un) else vn
            return NONFINITE
    for i in range(u.shape[0]):
        un = u_new[i]
        vn = v_new[i]
        code = OK
        if enforce & ENFORCE_NONNEG and (un < -tol or vn < -tol):
            code, value = NEGATIVE, min(un, vn)
        elif enforce & ENFORCE_MONOTONE and un < u[i] - tol:
            code, value = U_DECREASED, un - u[i]
        elif enforce & ENFORCE_MAX and un + vn > max_bound + tol:
            code, value = MAX_HEIGHT, un + vn
        elif enforce & ENFORCE_SLOPE and i > 0 and abs(un - u_new[i - 1]) > slope_bound + tol:
            code, value = SLOPE, abs(un - u_new[i - 1]) / dx
        if code != OK:
            info[0] = i
            info[1] = value
            return code
    return OK




@njit(cache=True, inline="always")
def node_2d(
    u: np.ndarray, u_new: np.ndarray, v_new: np.ndarray, kinds: np.ndarray, k: int, i: int,
    slope_bound: float, max_bound: float, tol: float, enforce: int, dx: float,
) -> tuple[int, float]:
    """Code and value of the first property that node ``(k, i)`` breaks (``OK`` if none)."""
    un = u_new[k, i]
    vn = v_new[k, i]
    if vn < 0.0 and vn >= -tol:
        vn = 0.0
    if enforce & ENFORCE_NONNEG and (un < -tol or vn < -tol):
        return NEGATIVE, min(un, vn)
    if enforce & ENFORCE_MONOTONE and un < u[k, i] - tol:
        return U_DECREASED, un - u[k, i]
    if enforce & ENFORCE_MAX and un + vn > max_bound + tol:
        return MAX_HEIGHT, un + vn
    if enforce & ENFORCE_SLOPE and kinds[k, i] != WALL:
        if i > 0 and kinds[k, i - 1] != WALL:
            d = abs(un - u_new[k, i - 1])
            if d > slope_bound + tol:
                return SLOPE, d / dx
        if k > 0 and kinds[k - 1, i] != WALL:
            d = abs(un - u_new[k - 1, i])
            if d > slope_bound + tol:
                return SLOPE, d / dx
    return OK, 0.0


@njit(cache=True, inline="always")
def breaks_2d(
    u: np.ndarray, u_new: np.ndarray, kinds: np.ndarray, k: int, i: int, un: float, vn: float,
    slope_bound: float, max_bound: float, tol: float, enforce: int,
) -> bool:
    """Whether node ``(k, i)``, its new layers ``un``, ``vn`` (round-off negatives of ``vn``
    set to zero), breaks a property: :func:`node_2d` is not ``OK``, in one expression of
    bitwise ors (no branch to mispredict on the way of a valid step)."""
    wall = kinds[k, i] == WALL
    west = i > 0 and not wall and kinds[k, i - 1] != WALL
    south = k > 0 and not wall and kinds[k - 1, i] != WALL
    limit = slope_bound + tol
    return (bool(enforce & ENFORCE_NONNEG) & ((un < -tol) | (vn < -tol))
            | bool(enforce & ENFORCE_MONOTONE) & (un < u[k, i] - tol)
            | bool(enforce & ENFORCE_MAX) & (un + vn > max_bound + tol)
            | bool(enforce & ENFORCE_SLOPE) & (
                west & (abs(un - u_new[k, i - 1]) > limit)
                | south & (abs(un - u_new[k - 1, i]) > limit)))


@njit(cache=True)
def first_in_row(
    u: np.ndarray, u_new: np.ndarray, v_new: np.ndarray, kinds: np.ndarray, k: int,
    slope_bound: float, max_bound: float, tol: float, enforce: int, dx: float,
) -> tuple[int, int]:
    """``(first non-finite node, first node that breaks a property)`` of row ``k`` as flat
    indices, ``size`` for none: the slow path, taken by a row whose pass found either."""
    ny, nx = u.shape
    size = ny * nx
    nonfinite = size
    bad = size
    for i in range(nx):
        if not (np.isfinite(u_new[k, i]) and np.isfinite(v_new[k, i])):
            nonfinite = min(nonfinite, k * nx + i)
        elif bad == size:
            code, _value = node_2d(u, u_new, v_new, kinds, k, i, slope_bound, max_bound, tol,
                                   enforce, dx)
            if code != OK:
                bad = k * nx + i
    return nonfinite, bad


@njit(cache=True, parallel=True)
def check_2d_kernel(
    u: np.ndarray,
    v: np.ndarray,
    u_new: np.ndarray,
    v_new: np.ndarray,
    dx: float,
    alpha: float,
    max_bound: float,
    tol: float,
    enforce: int,
    info: np.ndarray,
    kinds: np.ndarray,
) -> int:
    """:func:`check_2d` with the table's node kinds given (2 = wall)."""
    ny, nx = u.shape
    size = ny * nx
    slope_bound = alpha * (1.0 + TIE_RTOL) * dx
    du_max = 0.0
    dv_max = 0.0
    top = 0.0
    vmax = 0.0
    first_nonfinite = size
    first_bad = size
    for k in prange(ny):
        finite = 0.0  # stays 0 unless a value of the row is NaN or infinite
        broken = False
        for i in range(nx):
            un = u_new[k, i]
            vn = v_new[k, i]
            finite += (un - un) + (vn - vn)
            if vn < 0.0 and vn >= -tol:
                vn = 0.0
                v_new[k, i] = 0.0
            du_max = max(du_max, abs(un - u[k, i]))
            dv_max = max(dv_max, abs(vn - v[k, i]))
            top = max(top, un + vn)
            vmax = max(vmax, vn)
            broken |= breaks_2d(u, u_new, kinds, k, i, un, vn, slope_bound, max_bound, tol,
                                enforce)
        if broken or finite != 0.0:
            nonfinite, bad = first_in_row(u, u_new, v_new, kinds, k, slope_bound, max_bound,
                                          tol, enforce, dx)
            first_nonfinite = min(first_nonfinite, nonfinite)
            first_bad = min(first_bad, bad)
    return report_2d(u, u_new, v_new, kinds, first_nonfinite, first_bad, du_max, dv_max, top,
                     vmax, slope_bound, max_bound, tol, enforce, dx, info)


@njit(cache=True, inline="always")
def report_2d(
    u: np.ndarray, u_new: np.ndarray, v_new: np.ndarray, kinds: np.ndarray,
    first_nonfinite: int, first_bad: int, du_max: float, dv_max: float, top: float,
    vmax: float, slope_bound: float, max_bound: float, tol: float, enforce: int, dx: float,
    info: np.ndarray,
) -> int:
    """The code of a checked 2-D step and its ``info``, from the pass's reductions: the first
    non-finite node, else the first node that breaks a property (in row order)."""
    ny, nx = u.shape
    size = ny * nx
    if first_nonfinite < size:
        k, i = first_nonfinite // nx, first_nonfinite % nx
        info[0] = first_nonfinite
        info[1] = u_new[k, i] if not np.isfinite(u_new[k, i]) else v_new[k, i]
        return NONFINITE
    code = OK
    where = -1
    value = 0.0
    if first_bad < size:
        k, i = first_bad // nx, first_bad % nx
        code, value = node_2d(u, u_new, v_new, kinds, k, i, slope_bound, max_bound, tol,
                              enforce, dx)
        where = first_bad
    info[0] = where
    info[1] = value
    info[2] = du_max
    info[3] = dv_max
    info[4] = top
    info[5] = vmax
    return code


def check_2d(
    u: np.ndarray,
    v: np.ndarray,
    u_new: np.ndarray,
    v_new: np.ndarray,
    dx: float,
    alpha: float,
    max_bound: float,
    tol: float,
    enforce: int,
    info: np.ndarray,
    kinds: np.ndarray | None = None,
) -> int:
    """Check a tentative 2-D step; same codes and ``info`` layout as :func:`check_1d`.

    ``info[0]`` is the flat index ``k*(nx+1) + i`` of the first offending node in row order.
    The slope bound (8.4) is checked along both axes between every pair of neighbours except
    pairs with a wall (a wall's ``u`` does not enter slopes). The walls are ``kinds == 2``
    (the grid's node kinds; none when ``kinds`` is not given). The kernel runs in parallel over
    rows; the reported node is the first in row order whatever the threads.
    """
    if kinds is None:
        kinds = np.ones(u.shape, dtype=np.int8)
    return int(check_2d_kernel(u, v, u_new, v_new, dx, alpha, max_bound, tol, enforce, info,
                               kinds))
