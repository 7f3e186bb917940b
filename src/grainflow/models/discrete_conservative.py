"""The mass-conserving variant of the discrete model: (4.1)-(4.2) with flux-form transport.

Notes
-----
Deposition is (4.1) exactly as in :mod:`grainflow.models.discrete`. Transport uses the same
switching rules — the new standing layer decides which neighbours are lower, the splitting
coefficients ``r`` share a node's outflow among its steepest lower sides, nothing leaves a flat
node or a cavity, everything leaves a peak — but moves matter as fluxes between neighbours::

    q_{i->nb} = dt*beta*r_nb*(u_i - u_nb)/dx * v*_i/dx        (upwind, height units)
    q_{i->nb} = r_nb * v*_i                                   at a peak (Fig. 7(c))
    v_i^{j+1} = v*_i - sum_out q + sum_in q + dt*f_i

so ``mass(t) = mass(0) + inflow(t) - outflow(t)`` to round-off. In flux form, converging
transport piles matter up (the discrete counterpart of HK's ``beta*v*u_xx``, the term that makes
geysers). Without a source, an inflow limiter therefore scales the inflows of any node whose
total ``u + v`` would rise above the initial maximum of ``u + v`` (the ``bound`` the stepper
passes), so that it reaches that level and no more: Property 5.1 holds by construction. With a
source, 5.1 does not apply and the limiter is off. The limiter acts only at nodes that would
otherwise overshoot the initial maximum; everywhere else the transport is the plain upwind flux.

Stable step: ``dt <= min(1/(gamma*alpha), dx/(gamma*max v), dx/(beta*alpha))`` (total outflow
``<= v*``; :func:`grainflow.models.discrete.discrete_stable_step`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from grainflow.grids import ACTIVE, SINK, Grid
from grainflow.kernels import discrete1d, discrete2d
from grainflow.models.base import GUARANTEES, TIE_RTOL, Params
from grainflow.models.discrete import (
    discrete_stable_step,
    neighbours,
    reference_deposit,
    reference_deposit_2d,
    reference_drops_2d,
    reference_shares,
    reference_shares_2d,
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
        if grid.ndim == 2:  # Section 8: a flux through each x and y face, per-row outflow
            self._kinds = np.ascontiguousarray(grid.kinds)  # type: ignore[union-attr]
            self._faces = (np.zeros(grid.shape), np.zeros(grid.shape))
            self._rows = np.zeros(grid.shape[0])
        else:  # fluxes to the left and right
            self._q = (np.zeros(grid.shape), np.zeros(grid.shape))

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
            fx, fy = self._faces
            return float(
                discrete2d.step_conservative(
                    u, v, f, self._kinds, dt, self.grid.dx, p.alpha, p.beta, p.gamma, bound,
                    u_out, v_out, self._vs, fx, fy, self._rows,
                )
            )
        q_l, q_r = self._q
        return float(
            discrete1d.step_conservative(
                u, v, f, dt, self.grid.dx, p.alpha, p.beta, p.gamma, bound, u_out, v_out,
                self._vs, q_l, q_r,
            )
        )


def reference_step(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float, p: Params,
    bound: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One step of :class:`ConservativeDiscrete` in NumPy; returns ``(u_new, v_new, outflow)``."""
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit(u, v, dt, dx, p)
    r_l, r_r = reference_shares(u_new, eps)
    c = dt * p.beta / dx**2
    peak = np.zeros(u.shape, bool)
    peak[1:-1] = (u_new[:-2] - u_new[1:-1] <= eps) & (u_new[2:] - u_new[1:-1] <= eps)
    drop_l, drop_r = np.zeros_like(u), np.zeros_like(u)
    drop_l[1:-1] = u_new[1:-1] - u_new[:-2]
    drop_r[1:-1] = u_new[1:-1] - u_new[2:]
    q_l = np.where(peak, r_l * vs, c * r_l * drop_l * vs)
    q_r = np.where(peak, r_r * vs, c * r_r * drop_r * vs)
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

    ``q[d]`` is what each node sends toward ``d`` = W, E, S, N; a node about to rise above
    ``bound`` has its inflows (``q_E`` of its west neighbour, ``q_W`` of its east one, ``q_N``
    of the south, ``q_S`` of the north) scaled by one factor, in Jacobi sweeps.
    """
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit_2d(u, v, kinds, dt, dx, p)
    r = reference_shares_2d(u_new, kinds, eps)[:, 1:-1, 1:-1]
    d = reference_drops_2d(u_new, kinds)
    vc = vs[1:-1, 1:-1]
    act = kinds[1:-1, 1:-1] == ACTIVE
    peak = ~((d < -eps) & (d > -np.inf)).any(axis=0)
    c = dt * p.beta / dx**2
    q = np.zeros((4, *u.shape))
    flow = c * r * np.where(r > 0, d, 0.0) * vc
    q[:, 1:-1, 1:-1] = np.where(act, np.where(peak, r * vc, flow), 0.0)

    def inflows() -> tuple[np.ndarray, ...]:
        return q[1][1:-1, :-2], q[0][1:-1, 2:], q[3][:-2, 1:-1], q[2][2:, 1:-1]

    def outs() -> np.ndarray:
        return q[0, 1:-1, 1:-1] + q[1, 1:-1, 1:-1] + q[2, 1:-1, 1:-1] + q[3, 1:-1, 1:-1]

    for _ in range(discrete2d.LIMITER_SWEEPS if bound < np.inf else 0):
        ins = inflows()
        inflow = ins[0] + ins[1] + ins[2] + ins[3]
        after = u_new[1:-1, 1:-1] + vc - outs() + inflow
        bad = act & (inflow > 0) & (after > bound + 1e-14 * bound)
        if not bad.any():
            break
        theta = np.ones_like(inflow)
        theta[bad] = np.maximum(0.0, (bound - after + inflow)[bad] / inflow[bad])
        for i in ins:
            i *= theta
    ins = inflows()
    v_new = np.zeros_like(v)
    v_new[1:-1, 1:-1] = np.where(
        act, vc - outs() + (ins[0] + ins[1] + ins[2] + ins[3]) + dt * f[1:-1, 1:-1], 0.0
    )
    sink = [k == SINK for k in neighbours(kinds)]
    outflow = sum(float(q[j, 1:-1, 1:-1][act & sink[j]].sum()) for j in range(4)) * dx * dx
    return u_new, v_new, outflow
