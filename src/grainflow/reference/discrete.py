"""NumPy references of the paper's discrete model (4.1)-(4.2) and (8.1)-(8.2): the executable
specification the compiled kernels (:mod:`grainflow.kernels.discrete1d`,
:mod:`grainflow.kernels.discrete2d`, :mod:`grainflow.kernels.stencil_codegen`) are tested
against (:class:`PaperDiscrete` is :class:`grainflow.models.discrete.PaperDiscrete`). Imported by
tests and benchmarks only."""

from __future__ import annotations

import numpy as np

from grainflow.grids import ACTIVE, SINK, WALL
from grainflow.kernels.stencil import PAIR_COS, Stencil, stencil
from grainflow.models.base import TIE_RTOL, Params

__all__ = [
    "neighbours", "reference_deposit", "reference_deposit_2d", "reference_drops_2d",
    "reference_open", "reference_shares", "reference_shares_2d", "reference_split",
    "reference_step", "reference_step_2d", "reference_step_stencil", "shifted",
]


def reference_deposit(
    u: np.ndarray, v: np.ndarray, dt: float, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """(4.1) with the critical-angle cap; returns ``(u_new, v_star)``."""
    eps = TIE_RTOL * p.alpha * dx
    ui, ul, ur, vi = u[1:-1], u[:-2], u[2:], v[1:-1]
    drop = np.maximum(ui - ul, ui - ur)
    cap = np.maximum(np.minimum(ul, ur) + p.alpha * dx - ui, 0.0)
    slope = np.minimum(drop / dx, p.alpha)
    du = np.where(drop > eps, p.gamma * dt * (p.alpha - slope) * vi, np.minimum(vi, cap))
    u_new, vs = u.copy(), np.zeros_like(v)
    u_new[1:-1] += du
    vs[1:-1] = np.maximum(vi - (u_new[1:-1] - ui), 0.0)  # no -ulp(u) from round-off
    return u_new, vs


def reference_shares(u: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Splitting coefficients ``(r_left, r_right)`` of every node (zero at the edges)."""
    drop_l, drop_r = np.zeros_like(u), np.zeros_like(u)
    drop_l[1:-1] = u[1:-1] - u[:-2]
    drop_r[1:-1] = u[1:-1] - u[2:]
    low_l, low_r = drop_l > eps, drop_r > eps
    tie = np.abs(drop_l - drop_r) <= eps
    r_l = np.where(low_l & (~low_r | (drop_l > drop_r + eps)), 1.0, 0.0)
    r_r = np.where(low_r & (~low_l | (drop_r > drop_l + eps)), 1.0, 0.0)
    both_tied = low_l & low_r & tie
    r_l[both_tied] = r_r[both_tied] = 0.5
    return r_l, r_r


def reference_step(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """One step of :class:`PaperDiscrete`; returns ``(u_new, v_new, outflow)``."""
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit(u, v, dt, dx, p)
    r_l, r_r = reference_shares(u_new, eps)
    up_l = u_new[:-2] - u_new[1:-1]
    up_r = u_new[2:] - u_new[1:-1]
    flux = np.where(up_l > eps, r_r[:-2] * up_l * (vs[:-2] - vs[1:-1]), 0.0)
    flux += np.where(up_r > eps, r_l[2:] * up_r * (vs[2:] - vs[1:-1]), 0.0)
    inner = vs[1:-1] + dt * p.beta / dx**2 * flux
    peak = (up_l <= eps) & (up_r <= eps) & ((up_l < -eps) | (up_r < -eps))
    inner[peak] = 0.0
    v_new = np.zeros_like(v)
    v_new[1:-1] = inner + dt * f[1:-1]
    outflow = 0.0  # what the nodes next to the edges lose toward them
    for i, edge, above, r_edge, r_above in ((1, 0, 2, r_l[1], r_l[2]),
                                            (-2, -1, -3, r_r[-2], r_r[-3])):
        if u_new[i] - u_new[edge] > eps:
            rise = u_new[above] - u_new[i]
            outflow += r_edge * vs[i] if rise <= eps else (
                dt * p.beta / dx**2 * r_above * rise * vs[i])
    return u_new, v_new, float(outflow * dx)


# --- the same in 2-D (Section 8); the four neighbours of the interior nodes, as views --------


def neighbours(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Views ``(west, east, south, north)`` of ``a`` around the interior nodes ``a[1:-1, 1:-1]``."""
    return a[1:-1, :-2], a[1:-1, 2:], a[:-2, 1:-1], a[2:, 1:-1]


def reference_drops_2d(u: np.ndarray, kinds: np.ndarray) -> np.ndarray:
    """Drops ``u - u_nb`` of the interior nodes toward W, E, S, N (``-inf`` toward a wall)."""
    c = u[1:-1, 1:-1]
    return np.stack([
        np.where(w == WALL, -np.inf, c - n)
        for n, w in zip(neighbours(u), neighbours(kinds), strict=True)
    ])


def reference_deposit_2d(
    u: np.ndarray, v: np.ndarray, kinds: np.ndarray, dt: float, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """(8.1) with the critical-angle cap; returns ``(u_new, v_star)``."""
    eps = TIE_RTOL * p.alpha * dx
    act = kinds[1:-1, 1:-1] == ACTIVE
    vi = v[1:-1, 1:-1]
    drop = reference_drops_2d(u, kinds).max(axis=0)
    slope = np.clip(drop / dx, 0.0, p.alpha)
    cap = np.where(drop > -np.inf, p.alpha * dx - drop, np.inf)
    du = np.where(drop > eps, p.gamma * dt * (p.alpha - slope) * vi,
                  np.minimum(vi, np.maximum(cap, 0.0)))
    du = np.where(act, du, 0.0)
    u_new, vs = u.copy(), np.zeros_like(v)
    u_new[1:-1, 1:-1] += du
    vs[1:-1, 1:-1] = np.where(act, vi - du, 0.0)
    return u_new, vs


def reference_shares_2d(u: np.ndarray, kinds: np.ndarray, eps: float) -> np.ndarray:
    """Splitting coefficients ``r[d, k, i]``, ``d`` = W, E, S, N (zero off the table)."""
    d = reference_drops_2d(u, kinds)
    steep = (d > eps) & (d >= d.max(axis=0) - eps)
    count = np.maximum(steep.sum(axis=0), 1)
    r = np.zeros((4, *u.shape))
    r[:, 1:-1, 1:-1] = np.where(steep & (kinds[1:-1, 1:-1] == ACTIVE), 1.0 / count, 0.0)
    return r


def reference_step_2d(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
    p: Params,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One 2-D step of :class:`PaperDiscrete`; returns ``(u_new, v_new, outflow)``."""
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit_2d(u, v, kinds, dt, dx, p)
    r = reference_shares_2d(u_new, kinds, eps)
    c, vc = u_new[1:-1, 1:-1], vs[1:-1, 1:-1]
    kn = neighbours(kinds)
    ups = [np.where(k == WALL, 0.0, n - c) for n, k in zip(neighbours(u_new), kn, strict=True)]
    toward = (r[1][1:-1, :-2], r[0][1:-1, 2:], r[3][:-2, 1:-1], r[2][2:, 1:-1])
    flux = sum(
        np.where(up > eps, t * up * (n - vc), 0.0)
        for up, t, n in zip(ups, toward, neighbours(vs), strict=True)
    )
    higher = np.any([up > eps for up in ups], axis=0)
    lower = np.any([up < -eps for up in ups], axis=0)
    inner = np.where(higher, vc + dt * p.beta / dx**2 * flux, np.where(lower, 0.0, vc))
    act = kinds[1:-1, 1:-1] == ACTIVE
    v_new = np.zeros_like(v)
    v_new[1:-1, 1:-1] = np.where(act, inner + dt * f[1:-1, 1:-1], 0.0)
    # outflow: what a node next to sinks loses by (8.2), times its share toward them
    to_sink = sum(r[d, 1:-1, 1:-1] * (kn[d] == SINK) for d in range(4))
    gain = sum(np.where(up > eps, t * up, 0.0) for up, t in zip(ups, toward, strict=True))
    loss = np.where(higher, dt * p.beta / dx**2 * gain * vc, np.where(lower, vc, 0.0))
    outflow = float((to_sink * loss)[act].sum()) * dx * dx
    return u_new, v_new, outflow


# --- the same on a stencil of 4, 8 or 16 directions ---------------------------------------


def shifted(a: np.ndarray, dk: int, di: int, fill: float = 0.0) -> np.ndarray:
    """``a[k + dk, i + di]`` at every node ``(k, i)``, ``fill`` where that is off the array."""
    out = np.full(a.shape, fill, dtype=a.dtype)
    ny, nx = a.shape
    ks, ki = slice(max(0, -dk), min(ny, ny - dk)), slice(max(0, -di), min(nx, nx - di))
    out[ks, ki] = a[ks.start + dk: ks.stop + dk, ki.start + di: ki.stop + di]
    return out


def reference_open(kinds: np.ndarray, count: int) -> np.ndarray:
    """``open[d, k, i]``: direction ``d`` of the stencil is open from node ``(k, i)``."""
    st = stencil(count)
    act = kinds == ACTIVE
    out = np.zeros((count, *kinds.shape), bool)
    for d, (a, b) in enumerate(zip(st.dk.tolist(), st.di.tolist(), strict=True)):
        target = shifted(kinds, a, b, WALL)
        ok = act & (target != WALL)
        if a and b:  # the cells the segment passes between must be on the table
            if abs(a) == abs(b):
                cells = [(a, 0), (0, b)]
            elif abs(b) == 2:
                cells = [(0, b // 2), (a, b // 2)]
            else:
                cells = [(a // 2, 0), (a // 2, b)]
            for c in cells:
                ok &= shifted(kinds, *c, fill=SINK) == ACTIVE
        out[d] = ok
    return out


def reference_split(
    g: np.ndarray, eps: float, st: Stencil
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """How each node splits its rolling matter over the carriers of the stencil ``st``.

    ``g[d]`` are the reduced drops (``-inf`` toward a closed direction). Returns ``(r, a,
    paired, g1)``: ``r[d]`` the share toward ``d``; ``paired`` the nodes whose matter is split
    between the steepest carrier ``d1`` (the first within ``eps`` of the largest drop) and the
    steeper carrier ``d2`` beside it, 45 degrees apart, where ``d2`` is lower and either the
    only other steepest one or no steepest one at all, and its drop exceeds ``cos(45) g1``;
    there ``a[d1] = (g1 - g2 cos)/sin**2``, ``a[d2] = (g2 - g1 cos)/sin**2`` (the components
    of the plane's gradient through the two drops along the two directions) and ``r = a/g``.
    Every other node shares equally among its steepest carriers (``r = 1/m``; ``a = 0``), as
    with the four axis directions always. ``g1`` is the steepest carrier's drop (0 where the
    node sends nothing).
    """
    carrier = np.zeros(st.count, bool)
    carrier[list(st.carriers)] = True
    g = np.where(carrier[:, None, None], g, -np.inf)
    top = g.max(axis=0)
    steep = (g > eps) & (g >= top - eps) & (top > eps)
    m = steep.sum(axis=0)
    r = steep / np.maximum(m, 1)
    a = np.zeros_like(g)
    paired = np.zeros(top.shape, bool)
    if not st.paired:
        return r, a, paired, np.where(top > eps, top, 0.0)
    inv_s2 = 1.0 / (1.0 - PAIR_COS * PAIR_COS)
    d1 = np.argmax(steep, axis=0)
    prev, nxt = np.asarray(st.prev)[d1], np.asarray(st.next)[d1]
    pick = lambda d: np.take_along_axis(g, d[None], 0)[0]  # noqa: E731
    g1, gp, gn = pick(d1), pick(np.maximum(prev, 0)), pick(np.maximum(nxt, 0))
    d2 = np.where(gn >= gp, nxt, prev)
    g2 = np.where(gn >= gp, gn, gp)
    with np.errstate(invalid="ignore", over="ignore"):
        paired = ((m >= 1) & (m <= 2) & (g2 > eps) & (g2 > g1 * PAIR_COS)
                  & ((m == 1) | (g2 >= top - eps)))
    k, i = np.nonzero(paired)
    a1 = (g1[k, i] - g2[k, i] * PAIR_COS) * inv_s2
    a2 = (g2[k, i] - g1[k, i] * PAIR_COS) * inv_s2
    r[:, k, i] = 0.0
    a[d1[k, i], k, i], a[d2[k, i], k, i] = a1, a2
    r[d1[k, i], k, i], r[d2[k, i], k, i] = a1 / g1[k, i], a2 / g2[k, i]
    return r, a, paired, np.where(top > eps, g1, 0.0)


def reference_step_stencil(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
    p: Params,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One 2-D step of :class:`PaperDiscrete` on the stencil of ``p.directions`` in NumPy.

    Returns ``(u_new, v_new, outflow)``; with 4 directions it is :func:`reference_step_2d`.
    """
    st = stencil(p.directions)
    dks, dis, hs = st.dk.tolist(), st.di.tolist(), st.h.tolist()
    eps = TIE_RTOL * p.alpha * dx
    act = kinds == ACTIVE
    opn = reference_open(kinds, st.count)
    nbs = [shifted(u, dks[d], dis[d]) for d in range(st.count)]
    g = np.stack([np.where(opn[d], (u - nbs[d]) / hs[d], -np.inf) for d in range(st.count)])
    top = g.max(axis=0)
    ceiling = np.stack([np.where(opn[d], nbs[d] + p.alpha * hs[d] * dx, np.inf)
                        for d in range(st.count)]).min(axis=0)
    slope = np.minimum(np.where(top > eps, top, 0.0) / dx, p.alpha)
    du = np.where(top > eps, p.gamma * dt * (p.alpha - slope) * v,
                  np.minimum(v, np.maximum(ceiling - u, 0.0)))
    u_new = np.where(act, u + du, u)
    vs = np.where(act, np.maximum(v - (u_new - u), 0.0), 0.0)
    g = np.stack([np.where(opn[d], (u_new - shifted(u_new, dks[d], dis[d])) / hs[d], -np.inf)
                  for d in range(st.count)])
    r = reference_split(g, eps, st)[0] * act  # r[d]: share of a node toward d
    c = dt * p.beta / dx**2
    flux = np.zeros_like(u)
    speed = np.zeros_like(u)
    higher = np.zeros(u.shape, bool)
    lower = np.zeros(u.shape, bool)
    for d in st.carriers:
        back = (d + st.half) % st.count
        rise = np.where(opn[d], -g[d], 0.0)  # reduced rise toward d
        up = opn[d] & (rise > eps)
        higher |= up
        lower |= opn[d] & (rise < -eps)
        r_in = np.where(up, shifted(r[back], dks[d], dis[d]) * rise / hs[d], 0.0)
        flux += r_in * (shifted(vs, dks[d], dis[d]) - vs)
        speed += r_in
    v_new = np.where(higher, vs + c * flux, np.where(lower, 0.0, vs))
    v_new = np.where(act, v_new + dt * f, 0.0)
    loss = np.where(higher, c * speed * vs, np.where(lower, vs, 0.0))
    to_sink = sum(r[d] * (opn[d] & (shifted(kinds, dks[d], dis[d], ACTIVE) == SINK))
                  for d in st.carriers)
    outflow = float((to_sink * loss)[act].sum()) * dx * dx
    return u_new, v_new, outflow
