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
the slope ``drop/(h*dx)`` and carries ``dt*beta*r*slope*v*/(h*dx)``. With 8 or 16 directions a
node's matter is split between the two carriers (axes and diagonals) that bracket its steepest
descent, in the proportions that move it at ``beta*|grad u|`` down the gradient of a plane
(:mod:`grainflow.kernels.stencil_templates`); the knight's moves of 16 bound the slope only.

Stable step: ``dt <= min(1/(gamma*alpha), dx/(gamma*max v), dx/(beta*alpha))`` (``v* >= 0``,
no slope past ``alpha`` in one step, total outflow ``<= v*``;
:func:`grainflow.models.discrete_bounds.discrete_stable_step`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from grainflow.grids import Grid
from grainflow.kernels import discrete1d, loop, stencil_codegen
from grainflow.kernels.stencil import open_directions, stencil
from grainflow.models.base import GUARANTEES, Params
from grainflow.models.discrete_bounds import discrete_stable_step

__all__ = ["ConservativeDiscrete"]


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
            self._edges = np.zeros((len(self.stencil.forward_carriers), *grid.shape))
            self._rows = np.zeros(2 * grid.shape[0])  # per-row outflow, then the limiter's count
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
