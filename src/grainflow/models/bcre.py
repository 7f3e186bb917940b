"""The BCRE model (1.1)-(1.2) of Bouchaud, Cates, Ravi Prakash and Edwards.

Notes
-----
With a source ``f >= 0`` and the grain speed ``s > 0`` (``[model] s``)::

    v_t = s*v_x - gamma*(alpha - |u_x|)*v + f                   (1.1)
    u_t = gamma*(alpha - |u_x|)*v                                (1.2)

Grains roll *left* at the constant speed ``s``, whatever the slope under them: the model
describes one slope facing left (the paper: it "is also invalid when this slope changes sign").
On a pile, matter on the right slope rolls uphill over the ridge; ``max(u+v)`` is therefore not
bounded and ``max_height`` is not a guarantee.

Scheme: first-order upwind (from the right) in conservative form, flux ``-s*v_{i+1}``
through ``i+1/2``; exchange and SSPRK2 time stepping as in :mod:`grainflow.models.hk`.
Step bound ``dt <= min(1/(s/dx + gamma*alpha), dx/(gamma*max v))`` (``v >= 0``, slope bound).

Edges: ``u = v = 0`` at both edge nodes; the right edge feeds nothing, node 1 sends ``s*v_1``
over the left edge (the outflow). Conservative: ``ledger_error`` is at round-off.
"""

from __future__ import annotations

from typing import ClassVar

from grainflow.kernels.continuum1d import BCRE as BCRE_CODE
from grainflow.models.continuum import ContinuumBase

__all__ = ["BCRE"]


class BCRE(ContinuumBase):
    """BCRE model (1.1)-(1.2), upwind, SSPRK2 (see the module Notes); 1-D tables only.

    Its tendency is (1.2), (1.1) (:func:`grainflow.kernels.continuum1d.bcre_tendency`), with the
    grain speed ``s`` as its transport coefficient.
    """

    name: ClassVar[str] = "bcre"
    summary: ClassVar[str] = "BCRE PDE (1.1)-(1.2): grains roll left at speed s, upwind, SSPRK2"
    guarantees: ClassVar[frozenset[str]] = frozenset({"slope", "nonnegative", "monotone_u"})
    conservative: ClassVar[bool] = True
    code: ClassVar[int] = BCRE_CODE
    coef: ClassVar[str] = "s"
