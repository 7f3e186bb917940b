"""The paper's discrete model (4.1)-(4.4), as written: transport in advective form.

Notes
-----
Standing layer (4.1), with ``s`` the steepest downward one-sided slope at node ``i``::

    u_i^{j+1} = u_i^j + gamma*dt*(alpha - s)*v_i^j     if node i has a lower neighbour
    u_i^{j+1} = u_i^j + min(v_i^j, cap_i)              if it has none (flat or cavity)

with ``cap_i = min(u_{i-1}, u_{i+1}) + alpha*dx - u_i``: full conversion, but never above the
critical angle (the paper converts everything; see docs/models.md for why that breaks (4.4)).
Rolling layer (4.2), with ``v* = v - (u^{j+1} - u^j)`` and the slopes of the *new* standing
layer::

    v_i^{j+1} = v*_i + dt*beta*sum_{higher nb} r_nb * |u_x| * (v*_nb - v*_i)/dx   (Fig. 7(a),(b))
    v_i^{j+1} = 0                                     at a peak, Fig. 7(c)

plus ``dt*f_i`` from a source. The advective form does not conserve mass (the closing remark of
Section 7); the loss or gain is reported as ``ledger_error``.

Stable step: ``dt <= min(1/(gamma*alpha), dx/(gamma*max v), dx**2/(beta*R))`` keeps
``v* >= 0``, the slope bound (4.4) and the upwind update a convex combination (Properties
5.1-5.4), with ``R`` the largest ``sum r_nb*rise_nb`` of the state
(:mod:`grainflow.kernels.rates`), held between ``alpha*dx`` (one critical higher neighbour:
``dt <= dx/(beta*alpha)``) and the worst case of Remark 4.1, ``2*alpha*dx`` (``4*alpha*dx`` in
2-D). The stepper takes ``cfl`` times that and checks every step.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numba
import numpy as np

from grainflow.grids import ACTIVE, SINK, WALL, Grid
from grainflow.kernels import discrete1d, discrete2d, loop, rates, stencil_codegen
from grainflow.kernels.stencil import open_directions, stencil
from grainflow.models.base import GUARANTEES, TIE_RTOL, Params

if TYPE_CHECKING:
    from grainflow.models.discrete_conservative import ConservativeDiscrete

__all__ = ["PaperDiscrete", "discrete_stable_step", "reference_deposit", "reference_shares",
           "reference_step", "transport_rate"]


def transport_rate(
    model: PaperDiscrete, u: np.ndarray, v: np.ndarray, dt: float,
    scratch: tuple[np.ndarray, ...] | None = None,
) -> float:
    """The transport rate ``R`` of the paper variant's state (height units), for steps up to
    ``dt``.

    The largest ``sum r*rise`` over the higher neighbours at the nodes that carry rolling
    matter, each rise clipped at ``alpha*dx`` (``alpha*h*dx`` on a stencil;
    :mod:`grainflow.kernels.rates`), on the two estimates of the new standing layer: the
    deposit of (4.1)/(8.1) with ``dt -> 0`` (the cavity conversions only, which do not shrink
    with ``dt``) and with ``dt`` (a moving node's deposit grows linearly in it). A step of at
    most ``dt`` and at most ``dx**2/(beta*R)`` makes the transport a convex combination.
    ``scratch`` holds the two estimates, ``v*``, the per-row maxima and (2-D) the splitting
    coefficients of both estimates; without it they are allocated.
    """
    grid, params = model.grid, model.params
    dx, alpha, gamma = grid.dx, params.alpha, params.gamma
    if scratch is None:
        scratch = PaperDiscrete(params, grid)._scratch
    ua, ub, vs, rows, *marks = scratch
    eps = TIE_RTOL * alpha * dx
    st = getattr(model, "stencil", None)
    if u.ndim == 2 and st is not None and st.count > 4:
        kinds, opn, kernels = model._kinds, model.open_directions, model.kernels
        for est, t in ((ua, 0.0), (ub, dt)):
            kernels.deposit(u, v, kinds, opn, t, dx, alpha, gamma, eps, est, vs)
        return float(kernels.rate_paper(ua, ub, v, kinds, opn, dx, alpha, rows, *marks))
    if u.ndim == 2:
        kinds = model._kinds
        rates.estimates_2d(u, v, kinds, dt, dx, alpha, gamma, eps, ua, ub)
        return float(rates.rate_paper_2d(ua, ub, v, kinds, dx, alpha, rows, *marks))
    discrete1d.deposit(u, v, 0.0, dx, alpha, gamma, eps, ua, vs)
    discrete1d.deposit(u, v, dt, dx, alpha, gamma, eps, ub, vs)
    return float(rates.rate_paper_1d(ua, ub, v, dx, alpha))


def discrete_stable_step(
    model: PaperDiscrete | ConservativeDiscrete, u: np.ndarray, v: np.ndarray, worst: float,
    scratch: tuple[np.ndarray, ...] | None = None,
) -> float:
    """Step bound shared by both discrete variants (see the module Notes).

    ``min(1/(gamma*alpha), dx/(gamma*max v), dx**2/(beta*R))``. ``R`` is the transport rate of
    the current state (:func:`transport_rate`, for steps up to the other two bounds), held
    between one critical neighbour and the worst case of Remark 4.1, ``alpha*dx <= R <=
    worst*alpha*dx``: the step is never longer than one critical neighbour allows (``dt ~ dx``,
    also on a table where nothing rolls yet) and never shorter than the worst case. At
    ``worst = 1`` the two limits meet, and while nothing rolls ``R`` is the worst case: the
    state is not read. ``scratch`` is passed to :func:`transport_rate`.
    """
    params, grid = model.params, model.grid
    dx, alpha, gamma, beta = grid.dx, params.alpha, params.gamma, params.beta
    # a 2-D max on the kernels' threads (NumPy's is one thread)
    vmax = float(discrete2d.field_max(v, model._rows)) if v.ndim == 2 else float(v.max())
    dt = 1.0 / (gamma * alpha)
    if vmax > 0.0:
        dt = min(dt, dx / (gamma * vmax))
    if beta <= 0.0:
        return dt
    worst_dt = dx / (worst * beta * alpha)
    if vmax <= 0.0 or worst <= 1.0:  # at worst = 1 the two limits meet
        return min(dt, worst_dt)
    rate = transport_rate(model, u, v, dt, scratch)  # type: ignore[arg-type]
    # between one critical neighbour and the worst case (also against round-off)
    rate = min(max(rate, alpha * dx), worst * alpha * dx)
    return min(dt, max(dx * dx / (beta * rate), worst_dt))


class PaperDiscrete:
    """Discrete model (4.1)-(4.4) of Khapalov and Lapin, paper form."""

    name: ClassVar[str] = "discrete"
    kind: ClassVar[str] = "discrete"
    summary: ClassVar[str] = "the paper's difference equations (4.1)-(4.4), advective transport"
    guarantees: ClassVar[frozenset[str]] = GUARANTEES
    conservative: ClassVar[bool] = False

    def __init__(self, params: Params, grid: Grid) -> None:
        self.params = params
        self.grid = grid
        self._vs = np.zeros(grid.shape)
        self._rows = np.zeros(grid.shape[0])
        if grid.ndim == 2:  # Section 8: the 2-D kernels, with the table's node kinds
            self._kinds = np.ascontiguousarray(grid.kinds)  # type: ignore[union-attr]
            self.stencil = stencil(params.directions)
            self.open_directions = open_directions(self._kinds, self.stencil)
            self._mask = np.zeros(grid.shape, np.uint8)  # the new layer's splitting coefficients
        # the stable step's two estimates of the new standing layer, its v* (the step's: the
        # step writes it before reading it), per-row maxima, and in 2-D the splitting
        # coefficients of both estimates
        marks: tuple[np.ndarray, ...] = ()
        if grid.ndim == 2 and self.stencil.count > 4:  # and the stencil's kernels
            self.kernels = stencil_codegen.load(params.directions)
            marks = (np.zeros(grid.shape, np.uint32), np.zeros(grid.shape),
                     np.zeros(grid.shape, np.uint32), np.zeros(grid.shape))
        self._scratch = (np.zeros(grid.shape), np.zeros(grid.shape), self._vs, self._rows,
                         *marks)

    def _rings(self) -> tuple[np.ndarray, ...]:
        """Rings of rows for the loop's one-pass rate estimate, one band per thread."""
        bands, nx = max(numba.get_num_threads(), 1), self.grid.shape[-1]
        return (np.zeros((bands, rates.EST_RING, nx)), np.zeros((bands, rates.EST_RING, nx)),
                np.zeros((bands, rates.MASK_RING, nx), np.uint8),
                np.zeros((bands, rates.MASK_RING, nx), np.uint8))

    def loop_family(self) -> tuple[int, tuple[float, ...], tuple[np.ndarray, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        p, dx = self.params, self.grid.dx
        ua, ub, _, _, *marks = self._scratch
        if self.grid.ndim == 1:
            return loop.PAPER_1D, (dx, p.alpha, p.beta, p.gamma, 2.0), (self._vs, ua, ub)
        worst = float((1.0 / self.stencil.h).sum())
        if self.stencil.count == 4:
            return (loop.PAPER_2D, (dx, p.alpha, p.beta, p.gamma, 4.0),
                    (self._kinds, self._vs, self._rows, self._mask, *self._rings()))
        code = loop.PAPER_8 if self.stencil.count == 8 else loop.PAPER_16
        return (code, (dx, p.alpha, p.beta, p.gamma, worst),
                (self._kinds, self.open_directions, self._vs, ua, ub, self._rows, *marks))

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest step that keeps Properties 5.1-5.4 (see the module Notes)."""
        # the transport rate of the state, between one critical higher neighbour and the worst
        # case of Remark 4.1 (2 in 1-D, 4 in 2-D, each at most alpha*dx above; on a stencil
        # the sum of 1/h over its directions, each at most alpha*h*dx above)
        worst = 2.0 if v.ndim == 1 else float((1.0 / self.stencil.h).sum())
        return discrete_stable_step(self, u, v, worst, self._scratch)

    def step(
        self,
        u: np.ndarray,
        v: np.ndarray,
        f: np.ndarray,
        dt: float,
        u_out: np.ndarray,
        v_out: np.ndarray,
        bound: float = np.inf,
    ) -> float:
        """Advance by ``dt``; return the mass that reached the edge nodes.

        ``bound`` (the level of Property 5.1) is not needed: the advective update keeps it.
        """
        p = self.params
        if u.ndim == 2 and self.stencil.count > 4:
            return float(
                self.kernels.step_paper(
                    u, v, f, self._kinds, self.open_directions, dt, self.grid.dx, p.alpha,
                    p.beta, p.gamma, u_out, v_out, self._vs, self._rows, *self._scratch[4:6],
                )
            )
        if u.ndim == 2:
            return float(
                discrete2d.step_paper(
                    u, v, f, self._kinds, dt, self.grid.dx, p.alpha, p.beta, p.gamma,
                    u_out, v_out, self._vs, self._rows, self._mask,
                )
            )
        return float(
            discrete1d.step_paper(
                u, v, f, dt, self.grid.dx, p.alpha, p.beta, p.gamma, u_out, v_out, self._vs
            )
        )


# --- NumPy reference: the executable specification the compiled kernels are tested against ---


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
    vs[1:-1] = vi - (u_new[1:-1] - ui)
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
    to_sink = sum(r[d, 1:-1, 1:-1] * (kn[d] == 0) for d in range(4))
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
    vs = np.where(act, v - (u_new - u), 0.0)
    g = np.stack([np.where(opn[d], (u_new - shifted(u_new, dks[d], dis[d])) / hs[d], -np.inf)
                  for d in range(st.count)])
    top = g.max(axis=0)
    steep = (g > eps) & (g >= top - eps) & (top > eps) & act
    r = steep / np.maximum(steep.sum(axis=0), 1)  # r[d]: share of a node toward d
    c = dt * p.beta / dx**2
    flux = np.zeros_like(u)
    speed = np.zeros_like(u)
    higher = np.zeros(u.shape, bool)
    lower = np.zeros(u.shape, bool)
    for d in range(st.count):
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
                  for d in range(st.count))
    outflow = float((to_sink * loss)[act].sum()) * dx * dx
    return u_new, v_new, outflow
