"""NumPy references of the 2-D continuum kernels: the executable specification they are tested
against (:mod:`grainflow.kernels.gradient2d`, :mod:`grainflow.kernels.continuum2d`).

Written array-wise and independently of the compiled code: the slope ``G`` of the exchange
(eight one-sided slopes, second order where the stencil stays on the table, the octant planes,
the floor of the axis drops, the table's edge), the exchange, HK's flux form and the modified
model's upwind advection with its peak rule.
"""

from __future__ import annotations

import math

import numpy as np

from grainflow.grids import ACTIVE, SINK, WALL
from grainflow.kernels.gradient2d import AXIS, DIRECTIONS
from grainflow.models.base import TIE_RTOL, Params

__all__ = [
    "reference_exchange_2d",
    "reference_hk_tendency_2d",
    "reference_modified_tendency_2d",
    "reference_reach",
    "reference_slope_2d",
]

_PAD = 2


def _shifted(a: np.ndarray, dk: int, di: int, fill: float) -> np.ndarray:
    """``out[k, i] = a[k + dk, i + di]`` (``fill`` outside ``a``)."""
    p = np.pad(np.asarray(a, dtype=np.float64), _PAD, constant_values=fill)
    ny, nx = a.shape
    return p[_PAD + dk: _PAD + dk + ny, _PAD + di: _PAD + di + nx]


def _limited(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Van Leer's harmonic mean ``2*a*b/(a + b)`` where ``a*b > 0``, else 0."""
    both = a * b > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(both, 2.0 * a * b / np.where(both, a + b, 1.0), 0.0)


def _axis_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, d: int) -> np.ndarray:
    """First-order drop toward direction ``d``: ``u - u_d``, ``u/theta`` to a sink, ``-inf``
    toward a wall."""
    dk, di = DIRECTIONS[d]
    kn = _shifted(kinds, dk, di, SINK)
    with np.errstate(divide="ignore", invalid="ignore"):
        drop = np.where(kn == SINK, u / edges[d], u - _shifted(u, dk, di, 0.0))
    return np.where(kn == WALL, -np.inf, drop)


def _ray(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, d: int) -> np.ndarray:
    """Downward slope (times ``dx``) along direction ``d``; NaN toward a wall."""
    dk, di = DIRECTIONS[d]
    h = 1.0 if d % 2 == 0 else math.sqrt(2.0)
    kn = _shifted(kinds, dk, di, SINK)
    un = _shifted(u, dk, di, 0.0)
    second = ((kn == ACTIVE) & (_shifted(kinds, 2 * dk, 2 * di, SINK) == ACTIVE)
              & (_shifted(kinds, -dk, -di, SINK) == ACTIVE))
    corr = 0.5 * _limited(u - 2.0 * un + _shifted(u, 2 * dk, 2 * di, 0.0),
                         _shifted(u, -dk, -di, 0.0) - 2.0 * u + un)
    drop = (u - un) + np.where(second, corr, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(kn == SINK, u / (edges[d] * h), drop / h)
    return np.where(kn == WALL, np.nan, s)


def _octant(sa: np.ndarray, sg: np.ndarray) -> np.ndarray:
    q = math.sqrt(2.0) * sg - sa
    inside = (sa > 0.0) & (q >= 0.0) & (q <= sa)
    value = np.where(inside, np.sqrt(sa * sa + q * q), np.maximum(sa, sg))
    value = np.where(np.isnan(sa), np.where(np.isnan(sg), 0.0, sg), value)
    return np.where(np.isnan(sg) & ~np.isnan(sa), sa, value)


def reference_slope_2d(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, dx: float,
                       gradient: int) -> np.ndarray:
    """``G`` on the table's nodes (0 elsewhere)."""
    g = np.zeros_like(u, dtype=np.float64)
    for a in (0, 2, 4, 6):
        g = np.maximum(g, _axis_drop(u, kinds, edges, a))
    if gradient != AXIS:
        s = [_ray(u, kinds, edges, d) for d in range(8)]
        for a in (0, 2, 4, 6):
            for b in ((a + 1) % 8, (a + 7) % 8):
                g = np.maximum(g, _octant(s[a], s[b]))
    return np.where(kinds == ACTIVE, g / dx, 0.0)


def reference_reach(kinds: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The shortest link from a node to the table's edge over ``dx``, at most 1."""
    out = np.ones(kinds.shape)
    for k, i in zip(*np.nonzero(kinds == ACTIVE), strict=True):
        for d, (dk, di) in enumerate(DIRECTIONS):
            if kinds[k + dk, i + di] == SINK:
                out[k, i] = min(out[k, i], edges[d, k, i] * (1.0 if d % 2 == 0 else math.sqrt(2)))
    return out


def reference_exchange_2d(u: np.ndarray, v: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
                          dx: float, p: Params, gradient: int) -> np.ndarray:
    """``gamma*reach*max(alpha - G, 0)*v`` on the table, 0 elsewhere."""
    g = reference_slope_2d(u, kinds, edges, dx, gradient)
    du = p.gamma * reference_reach(kinds, edges) * np.maximum(p.alpha - g, 0.0) * v
    return np.where(kinds == ACTIVE, du, 0.0)


def reference_hk_tendency_2d(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
    dx: float, p: Params, gradient: int,
) -> tuple[np.ndarray, np.ndarray, float]:
    """2-D HK, ``beta*div(v*grad u)`` in upwind flux form: ``(du, dv, outflow rate)``."""
    du = reference_exchange_2d(u, v, kinds, edges, dx, p, gradient)
    act = kinds == ACTIVE
    net = np.zeros_like(u, dtype=np.float64)
    out = 0.0
    for a in (0, 2, 4, 6):
        dk, di = DIRECTIONS[a]
        kn = _shifted(kinds, dk, di, SINK)
        g = np.where(kn == WALL, 0.0, _axis_drop(u, kinds, edges, a)) / dx
        q = p.beta * np.where(g > 0, g * v, g * _shifted(v, dk, di, 0.0))
        net += q
        out += float(q[act & (kn == SINK) & (g > 0)].sum())
    dv = np.where(act, -net / dx - du + f, 0.0)
    return du, dv, out * dx


def reference_modified_tendency_2d(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
    dx: float, p: Params, gradient: int,
) -> tuple[np.ndarray, np.ndarray, float]:
    """2-D (8.5)-(8.6), ``beta*grad u . grad v`` upwinded, peaks drained: ``(du, dv, outflow)``."""
    du = reference_exchange_2d(u, v, kinds, edges, dx, p, gradient)
    eps = TIE_RTOL * p.alpha * dx
    act = kinds == ACTIVE
    adv = np.zeros_like(u, dtype=np.float64)
    drops = np.zeros_like(adv)
    fed = np.zeros(u.shape, dtype=bool)
    out = 0.0
    for a in (0, 2, 4, 6):
        dk, di = DIRECTIONS[a]
        kn = _shifted(kinds, dk, di, SINK)
        d = np.where(kn == WALL, 0.0, _axis_drop(u, kinds, edges, a))
        higher = d < -eps
        fed |= higher
        adv += np.where(higher, -d * (_shifted(v, dk, di, 0.0) - v), 0.0)
        drops += np.maximum(d, 0.0)
        out += float((d * v)[act & (kn == SINK) & (d > 0)].sum())
    adv = np.where(fed, adv, -drops * v)
    dv = np.where(act, p.beta / dx**2 * adv - du + f, 0.0)
    return du, dv, p.beta * out
