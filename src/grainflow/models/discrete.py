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

In 2-D with 8 or 16 directions (``[model] directions``) the splitting coefficients ``r_nb`` of a
node split its matter between the two carriers (axes and diagonals) that bracket its steepest
descent, so that on a plane ``sum r_nb*rise_nb*e_nb`` is the gradient
(:mod:`grainflow.kernels.stencil_templates`); the worst case of Remark 4.1 is then
``sum alpha*dx/h`` over the carriers (``4 + 4/sqrt(2)`` times ``alpha*dx``), and the knight's
moves of 16 bound the slope in (8.1) and (8.4) but carry nothing.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from grainflow.grids import WALL, Grid
from grainflow.kernels import discrete1d, discrete2d, loop, stencil_codegen
from grainflow.kernels.stencil import open_directions, stencil
from grainflow.models.base import GUARANTEES, Params
from grainflow.models.discrete_bounds import discrete_stable_step

__all__ = ["PaperDiscrete"]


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
            self._span = np.zeros((grid.shape[0], 2), np.int64)  # each row's rolling matter
            self._walls = bool((self._kinds == WALL).any())  # else no kernel reads the kinds
        # the stable step's two estimates of the new standing layer, its v* (the step's: the
        # step writes it before reading it), per-row maxima, and on a stencil of 8 or 16
        # directions the splitting coefficients of both estimates (the first pair also the
        # step's) and each row's spans: of nodes where v > 0, where the estimate with dt -> 0
        # is not u, where the first pair holds the shares of u (kernels/stencil_paper.py)
        marks: tuple[np.ndarray, ...] = ()
        if grid.ndim == 2 and self.stencil.count > 4:  # and the stencil's kernels
            self.kernels = stencil_codegen.load(params.directions)
            shares = (2, *grid.shape)  # toward the lower and the higher of two directions
            marks = (np.zeros(grid.shape, np.uint32), np.zeros(shares),
                     np.zeros(grid.shape, np.uint32), np.zeros(shares),
                     np.zeros((grid.shape[0], 6), np.int64))
        self._scratch = (np.zeros(grid.shape), np.zeros(grid.shape), self._vs, self._rows,
                         *marks)

    def loop_family(self) -> tuple[int, tuple[float, ...], tuple[np.ndarray, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        p, dx = self.params, self.grid.dx
        ua, ub, _, _, *marks = self._scratch
        if self.grid.ndim == 1:
            return loop.PAPER_1D, (dx, p.alpha, p.beta, p.gamma, 2.0), (self._vs, ua, ub)
        worst = self._worst()
        if self.stencil.count == 4:
            return (loop.PAPER_2D, (dx, p.alpha, p.beta, p.gamma, 4.0, float(self._walls)),
                    (self._kinds, self._vs, ua, ub, self._rows, self._mask, self._span))
        code = loop.PAPER_8 if self.stencil.count == 8 else loop.PAPER_16
        return (code, (dx, p.alpha, p.beta, p.gamma, worst),
                (self._kinds, self.open_directions, self._vs, ua, ub, self._rows, *marks))

    def _worst(self) -> float:
        """Remark 4.1's worst case on the stencil: every carrier a critical higher neighbour
        whose whole share comes this way, the sum of ``1/h`` over the carriers."""
        return float(sum(1.0 / self.stencil.h[d] for d in self.stencil.carriers))

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest step that keeps Properties 5.1-5.4 (see the module Notes)."""
        # the transport rate of the state, between one critical higher neighbour and the worst
        # case of Remark 4.1 (2 in 1-D, 4 in 2-D, each at most alpha*dx above; on a stencil
        # the sum of 1/h over its directions, each at most alpha*h*dx above)
        worst = 2.0 if v.ndim == 1 else self._worst()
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
                    self._scratch[8], False,
                )
            )
        if u.ndim == 2:
            return float(
                discrete2d.step_paper(
                    u, v, f, self._kinds, dt, self.grid.dx, p.alpha, p.beta, p.gamma,
                    u_out, v_out, self._vs, self._rows, self._mask, self._span, self._walls,
                )
            )
        return float(
            discrete1d.step_paper(
                u, v, f, dt, self.grid.dx, p.alpha, p.beta, p.gamma, u_out, v_out, self._vs
            )
        )
