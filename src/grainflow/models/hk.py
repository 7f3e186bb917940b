"""The Hadeler-Kuttler model (1.3)-(1.4): the two-layer sandpile system the paper argues with.

Notes
-----
The model, with a source ``f >= 0`` poured onto the rolling layer::

    v_t = beta*(v*u_x)_x - gamma*(alpha - |u_x|)*v + f        (1.3)
    u_t = gamma*(alpha - |u_x|)*v                              (1.4)

Scheme (method of lines, first order in space, second order in time):

* transport ``beta*(v*u_x)_x``: conservative finite volumes, upwind. The flux through the
  interface ``i+1/2`` is ``q = -beta*(u_{i+1} - u_i)/dx * v_up``, ``v_up`` taken on the higher
  side, so matter moves downhill at the speed ``beta*|u_x|``;
* exchange ``gamma*(alpha - |u_x|)*v``: ``|u_x|`` by the upwind (Godunov / Rouy-Tourin)
  approximation of the eikonal term, ``max(u_i - u_{i-1}, u_i - u_{i+1}, 0)/dx``;
* time: the explicit two-stage strong-stability-preserving Runge-Kutta scheme (SSPRK2, Heun
  in Shu-Osher form, :data:`grainflow.models.continuum.SCHEMES`), a convex combination of forward
  Euler steps, so every property one Euler step keeps is kept by the whole step.

The approach follows the explicit finite-difference scheme of M. Falcone and S. Finzi Vita,
*A finite-difference approximation of a two-layer system for growing sandpiles*, SIAM J. Sci.
Comput. 28 (2006) 1120-1132 (an upwind discretisation of the eikonal equation for ``u``
coupled to an upwind one for the advection of ``v``, explicit under a CFL condition), with the
strong-stability-preserving time stepping of Gottlieb, Shu and Tadmor (SIAM Review 43 (2001)
89-112); the formulas above are the ones implemented (docs/continuum.md).

Stability (each Euler stage): ``dt <= 1/max_i(beta*(sum of drops at i)/dx^2 +
gamma*(alpha - |u_x|_i))`` keeps ``v >= 0``, and ``dt <= dx/(gamma*max v)`` keeps
``|u_x| <= alpha`` and ``u`` non-decreasing. Hence :attr:`HadelerKuttler.guarantees` holds
``slope``, ``nonnegative`` and ``monotone_u`` — *not* ``max_height``: HK has geysers (2.3).

Edges: the edge nodes hold ``u = v = 0``; the flux into them leaves the table (outflow
boundary for the rolling layer) and nothing enters from them. Because the transport is in flux
form and the exchange moves matter between the layers of one node, the mass ledger
``mass(t) - mass(0) - inflow(t) + outflow(t)`` is zero to round-off.
"""

from __future__ import annotations

from typing import Any, ClassVar

from grainflow.kernels import continuum2d
from grainflow.kernels.continuum1d import HK
from grainflow.models.continuum import ContinuumBase

__all__ = ["HadelerKuttler"]


class HadelerKuttler(ContinuumBase):
    """Hadeler-Kuttler model (1.3)-(1.4), finite-volume upwind, SSPRK2 (see the module Notes).

    Its tendency is (1.4), (1.3) (:func:`grainflow.kernels.continuum1d.hk_tendency`). On a 2-D
    table: ``v_t = beta*div(v*grad u) - gamma*(alpha - G)*v + f``, in flux form over
    the four faces of each node (:func:`grainflow.kernels.continuum2d.hk_tendency`), ``G`` the
    slope of :mod:`grainflow.kernels.gradient2d` (``[model] gradient``), slopes toward a sink
    taken to the table's edge.
    """

    name: ClassVar[str] = "hk"
    summary: ClassVar[str] = "Hadeler-Kuttler PDE (1.3)-(1.4), finite-volume upwind, SSPRK2"
    guarantees: ClassVar[frozenset[str]] = frozenset({"slope", "nonnegative", "monotone_u"})
    conservative: ClassVar[bool] = True
    code: ClassVar[int] = HK
    kernel_2d: ClassVar[Any] = continuum2d.hk_tendency
    downhill: ClassVar[bool] = True
