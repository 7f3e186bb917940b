"""The mass-conserving variant of the discrete model: (4.1)-(4.2) in rate and flux form.

Notes
-----
The variant keeps the paper's one-sided slopes and splitting coefficients, but none of its
instantaneous rules, which act once per step whatever its length and so make results depend on
the step (docs/models.md measures it). Deposition is (4.1)'s moving line at every node, with
``s`` the steepest downward one-sided slope and ``s = 0`` where no neighbour is lower::

    u_i^{j+1} = u_i^j + gamma*dt*(alpha - s_i)*v_i^j          v*_i = v_i^j - (u_i^{j+1} - u_i^j)

so a flat node or a cavity converts its rolling layer at the rate ``gamma*alpha`` (the paper's
"abrupt halt and full conversion" is the limit ``gamma -> inf``). Transport uses the slopes of
the new standing layer; every node, a peak included, sends to its steepest lower sides::

    q_{i->nb} = dt*beta*r_nb*min(u_i - u_nb, alpha*dx)/dx * v*_i/dx   (upwind, height units)
    v_i^{j+1} = v*_i - sum_out q + sum_in q + dt*f_i

so ``mass(t) = mass(0) + inflow(t) - outflow(t)`` to round-off. In flux form, converging
transport piles matter up (the discrete counterpart of HK's ``beta*v*u_xx``, the term that makes
geysers). Without a source, an inflow limiter therefore scales the inflows of any node whose
total ``u + v`` would rise above the initial maximum of ``u + v`` (the ``bound`` the stepper
passes), so that it reaches that level and no more: Property 5.1 holds by construction. With a
source, 5.1 does not apply and the limiter is off.

In 2-D (Section 8, (8.1)-(8.2)) the same rules run on a stencil of 4, 8 or 16 directions
(``[model] directions``, :mod:`grainflow.kernels.stencil`): a direction of length ``h*dx`` has
the slope ``drop/(h*dx)`` and carries ``dt*beta*r*slope*v*/(h*dx)``.

Stable step: ``dt <= min(1/(gamma*alpha), dx/(gamma*max v), dx/(beta*alpha))`` (``v* >= 0``,
no slope past ``alpha`` in one step, total outflow ``<= v*``;
:func:`grainflow.models.discrete.discrete_stable_step`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from grainflow.grids import ACTIVE, SINK, WALL, Grid
from grainflow.kernels import discrete1d, loop, stencil_codegen
from grainflow.kernels.stencil import open_directions, stencil
from grainflow.kernels.stencil_templates import LIMITER_SWEEPS
from grainflow.models.base import GUARANTEES, TIE_RTOL, Params
from grainflow.models.discrete import (
    discrete_stable_step,
    reference_open,
    reference_shares,
    shifted,
)

__all__ = ["ConservativeDiscrete", "reference_step"]


class ConservativeDiscrete:
    """Mass-conserving discrete model: the paper's switching rules, flux-form transport."""

    name: ClassVar[str] = "discrete-conservative"
    kind: ClassVar[str] = "discrete"
    summary: ClassVar[str] = "(4.1)-(4.4) with flux-form transport: conserves mass to round-off"
    guarantees: ClassVar[frozenset[str]] = GUARANTEES
    conservative: ClassVar[bool] = True

    def __init__(self, params: Params, grid: Grid) -> None:
        self.params = params
        self.grid = grid
        self._vs = np.zeros(grid.shape)  # the intermediate rolling layer v*
        if grid.ndim == 2:  # Section 8: one signed flux per segment of the stencil, per-row outflow
            self._kinds = np.ascontiguousarray(grid.kinds)  # type: ignore[union-attr]
            self.stencil = stencil(params.directions)
            self.kernels = stencil_codegen.load(params.directions)
            self.open_directions = open_directions(self._kinds, self.stencil)
            self._edges = np.zeros((self.stencil.half, *grid.shape))
            self._rows = np.zeros(grid.shape[0])
        else:  # fluxes to the left and right
            self._q = (np.zeros(grid.shape), np.zeros(grid.shape))

    def loop_family(self) -> tuple[int, tuple[float, ...], tuple[np.ndarray, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        p, dx = self.params, self.grid.dx
        prm = (dx, p.alpha, p.beta, p.gamma)
        if self.grid.ndim == 1:
            return loop.CONSERVATIVE_1D, prm, (self._vs, *self._q)
        code = {4: loop.CONSERVATIVE_4, 8: loop.CONSERVATIVE_8,
                16: loop.CONSERVATIVE_16}[self.stencil.count]
        return code, prm, (self._kinds, self.open_directions, self._vs, self._edges, self._rows)

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest step that keeps Properties 5.1-5.4 (see the module Notes)."""
        # worst case: the shares sum to 1, so it is one critical neighbour, the cap of the
        # state-based rate: the state cannot lengthen the step (docs/models.md)
        return discrete_stable_step(self, u, v, 1.0)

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
        """Advance by ``dt``; return the mass that left over the edges (``-1`` if invalid).

        ``bound`` is the level no node's total may exceed (Property 5.1): the initial maximum
        of ``u + v`` when no source pours, ``inf`` otherwise.
        """
        p = self.params
        if u.ndim == 2:
            return float(
                self.kernels.step_conservative(
                    u, v, f, self._kinds, self.open_directions, dt, self.grid.dx, p.alpha,
                    p.beta, p.gamma, bound, u_out, v_out, self._vs, self._edges, self._rows,
                )
            )
        q_l, q_r = self._q
        return float(
            discrete1d.step_conservative(
                u, v, f, dt, self.grid.dx, p.alpha, p.beta, p.gamma, bound, u_out, v_out,
                self._vs, q_l, q_r,
            )
        )


def reference_deposit_rate(
    u: np.ndarray, v: np.ndarray, dt: float, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """(4.1) at a finite rate everywhere (``s = 0`` with no lower side); ``(u_new, v_star)``."""
    eps = TIE_RTOL * p.alpha * dx
    ui, vi = u[1:-1], v[1:-1]
    drop = np.maximum(ui - u[:-2], ui - u[2:])
    slope = np.where(drop > eps, np.minimum(drop / dx, p.alpha), 0.0)
    du = p.gamma * dt * (p.alpha - slope) * vi
    u_new, vs = u.copy(), np.zeros_like(v)
    u_new[1:-1] += du
    vs[1:-1] = vi - du
    return u_new, vs


def reference_step(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float, p: Params,
    bound: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One step of :class:`ConservativeDiscrete` in NumPy; returns ``(u_new, v_new, outflow)``."""
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit_rate(u, v, dt, dx, p)
    r_l, r_r = reference_shares(u_new, eps)
    c = dt * p.beta / dx**2
    drop_l, drop_r = np.zeros_like(u), np.zeros_like(u)
    drop_l[1:-1] = np.minimum(u_new[1:-1] - u_new[:-2], p.alpha * dx)
    drop_r[1:-1] = np.minimum(u_new[1:-1] - u_new[2:], p.alpha * dx)
    q_l = np.where(r_l > 0, c * r_l * drop_l * vs, 0.0)
    q_r = np.where(r_r > 0, c * r_r * drop_r * vs, 0.0)
    n = u.size - 1
    for sweep in range(discrete1d.LIMITER_SWEEPS if bound < np.inf else 0):
        settled = True
        for i in range(1, n) if sweep % 2 == 0 else range(n - 1, 0, -1):
            inflow = q_r[i - 1] + q_l[i + 1]
            after = u_new[i] + vs[i] - q_l[i] - q_r[i] + inflow
            if inflow > 0 and after > bound + 1e-14 * bound:
                theta = max(0.0, (bound - after + inflow) / inflow)
                q_r[i - 1] *= theta
                q_l[i + 1] *= theta
                settled = False
        if settled:
            break
    v_new = np.zeros_like(v)
    v_new[1:-1] = vs[1:-1] - q_l[1:-1] - q_r[1:-1] + q_r[:-2] + q_l[2:] + dt * f[1:-1]
    return u_new, v_new, float((q_l[1] + q_r[-2]) * dx)


def reference_step_2d(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
    p: Params, bound: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One 2-D step of :class:`ConservativeDiscrete` in NumPy; returns ``(u_new, v_new, outflow)``.

    ``q[d]`` is what each node sends along direction ``d`` of the stencil of
    ``p.directions``; a node about to rise above ``bound`` has all its inflows scaled by one
    factor, in Jacobi sweeps.
    """
    st = stencil(p.directions)
    dks, dis, hs = st.dk.tolist(), st.di.tolist(), st.h.tolist()
    eps = TIE_RTOL * p.alpha * dx
    act = kinds == ACTIVE
    opn = reference_open(kinds, st.count)

    def reduced_drops(w: np.ndarray) -> np.ndarray:
        return np.stack([np.where(opn[d], (w - shifted(w, dks[d], dis[d])) / hs[d], -np.inf)
                         for d in range(st.count)])

    top = reduced_drops(u).max(axis=0)
    slope = np.where(top > eps, np.minimum(top / dx, p.alpha), 0.0)
    du = np.where(act, p.gamma * dt * (p.alpha - slope) * v, 0.0)
    u_new = u + du
    vs = np.where(act, v - du, 0.0)
    g = reduced_drops(u_new)
    top = g.max(axis=0)
    steep = (g > eps) & (g >= top - eps) & (top > eps)
    r = steep / np.maximum(steep.sum(axis=0), 1)
    c = dt * p.beta / dx**2
    q = np.where(steep, c * r * np.minimum(np.where(steep, g, 0.0), p.alpha * dx) * vs
                 / np.asarray(hs)[:, None, None],
                 0.0)

    def inflows() -> np.ndarray:  # what arrives at each node along each direction
        return np.stack([shifted(q[(d + st.half) % st.count], dks[d], dis[d])
                         for d in range(st.count)]) * opn

    for _ in range(LIMITER_SWEEPS if bound < np.inf else 0):
        ins = inflows()
        inflow = ins.sum(axis=0)
        after = u_new + vs - q.sum(axis=0) + inflow
        bad = act & (inflow > 0) & (after > bound + 1e-14 * bound)
        if not bad.any():
            break
        theta = np.ones_like(inflow)
        theta[bad] = np.maximum(0.0, (bound - after + inflow)[bad] / inflow[bad])
        for d in range(st.count):  # what is sent along d, by the factor of its receiver
            q[d] *= shifted(theta, dks[d], dis[d], 1.0)
    v_new = np.where(act, vs - q.sum(axis=0) + inflows().sum(axis=0) + dt * f, 0.0)
    to_sink = np.stack([shifted(kinds, dks[d], dis[d], WALL) == SINK for d in range(st.count)])
    outflow = float((q * to_sink * opn).sum()) * dx * dx
    return u_new, v_new, outflow
