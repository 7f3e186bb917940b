"""The modified model (2.4)-(2.5): Hadeler-Kuttler without the term ``beta*v*u_xx``.

Notes
-----
With a source ``f >= 0``::

    v_t = beta*v_x*u_x - gamma*(alpha - |u_x|)*v + f           (2.4)
    u_t = gamma*(alpha - |u_x|)*v                               (2.5)

Scheme: ``v_t = beta*u_x*v_x`` is the advection ``v_t + c*v_x = 0`` with the downhill speed
``c = -beta*u_x``; it is discretised by first-order upwinding on the interfaces::

    (beta*u_x*v_x)_i ~ beta/dx^2 * sum_{nb higher} (u_nb - u_i)*(v_nb - v_i),

each neighbour higher by more than ``eps = TIE_RTOL*alpha*dx`` bringing its rolling layer at
the speed of the slope between them. The characteristics of (2.4) run downhill and start at
ridges; a node that neither neighbour is higher than (a peak, a ridge, the edge of a plateau)
has no upwind value, and what rolls there leaves down both sides at the speed of its slopes,
as at the discrete models' peak (4.2)::

    (beta*u_x*v_x)_i ~ -beta/dx^2 * (sum of drops at i)*v_i          (no neighbour higher)

(HK's flux form at that node). Without it the ridge node reads ``v_t = f`` and the rolling
layer grows like ``f*t`` under a constant source. With it the stationary pile under ``f`` on
``[0, L]`` is ``u = alpha*min(x, L - x)``, ``v = f*|x - L/2|/(alpha*beta)`` (on each face
``-beta*alpha*v_x*sign = -f``, ``v = 0`` where the characteristics start); the scheme's
stationary layer is that plus ``f*dx/(2*alpha*beta)`` (the peak's own content), first order,
and its outflow then equals the inflow exactly (docs/continuum.md).

Exchange and time stepping are those of :mod:`grainflow.models.hk` (upwind ``|u_x|``, SSPRK2).
One forward Euler stage writes ``(u+v)_i`` as a convex combination of ``(u+v)_i`` and values
``u_i + v_nb <= (u+v)_nb``, or (at a peak) lowers it, so ``max(u+v)`` never rises without a
source: the discrete counterpart of Prop. 2.1. Hence all four guarantees hold under the step
bound ``dt <= min(1/max_i(beta*R_i/dx^2 + gamma*(alpha - |u_x|_i)), dx/(gamma*max v))``, ``R_i``
the sum of the rises at ``i`` (of its drops where no neighbour is higher).

Edges: ``u = v = 0`` held at the edge nodes; an edge node is never upwind of node 1 (it is
lower), so it needs no ghost value. The reported outflow is the flux
``beta*(u_1 - u_0)/dx*v_1`` (and its mirror) through the edge interfaces. The advective form
is not conservative: every node a higher neighbour feeds creates or destroys mass at the rate
``-beta*v*u_xx`` (the dropped term), which ``ledger_error`` shows.
"""

from __future__ import annotations

from typing import Any, ClassVar

from grainflow.kernels import continuum2d
from grainflow.kernels.continuum1d import MODIFIED
from grainflow.models.base import GUARANTEES
from grainflow.models.continuum import ContinuumBase

__all__ = ["ModifiedModel"]


class ModifiedModel(ContinuumBase):
    """Modified model (2.4)-(2.5), upwind advection, SSPRK2 (see the module Notes).

    Its tendency is (2.5), (2.4) (:func:`grainflow.kernels.continuum1d.modified_tendency`). On
    a 2-D table: (8.5)-(8.6) with ``gamma*(alpha - G)*v`` as the exchange (``G`` of
    :mod:`grainflow.kernels.gradient2d`), ``beta*grad u . grad v`` upwinded over the four faces
    and a node no neighbour is higher than (an apex, a ridge) drained down every falling
    direction (:func:`grainflow.kernels.continuum2d.modified_tendency`).
    """

    name: ClassVar[str] = "modified"
    summary: ClassVar[str] = "HK without beta*v*u_xx (2.4)-(2.5), upwind advection, SSPRK2"
    guarantees: ClassVar[frozenset[str]] = GUARANTEES
    conservative: ClassVar[bool] = False
    code: ClassVar[int] = MODIFIED
    kernel_2d: ClassVar[Any] = continuum2d.modified_tendency
    downhill: ClassVar[bool] = False
