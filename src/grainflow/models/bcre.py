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

from typing import Any, ClassVar

import numpy as np

from grainflow.grids import Grid1D
from grainflow.kernels.continuum1d import BCRE as BCRE_CODE
from grainflow.models.base import Params
from grainflow.models.hk import Line, reference_exchange, require_1d

__all__ = ["BCRE", "reference_tendency"]


class BCRE:
    """BCRE model (1.1)-(1.2), upwind, SSPRK2 (see the module Notes)."""

    name: ClassVar[str] = "bcre"
    kind: ClassVar[str] = "continuum"
    summary: ClassVar[str] = "BCRE PDE (1.1)-(1.2): grains roll left at speed s, upwind, SSPRK2"
    guarantees: ClassVar[frozenset[str]] = frozenset({"slope", "nonnegative", "monotone_u"})
    conservative: ClassVar[bool] = True
    scheme: ClassVar[str] = "ssprk2"

    def __init__(self, params: Params, grid: Grid1D) -> None:
        self.params = params
        self.grid = require_1d(grid, self.name)
        self.kernels = Line(self.grid, BCRE_CODE, params.s)

    def stable_step(self, u: np.ndarray, v: np.ndarray) -> float:
        """Largest forward Euler step keeping ``v >= 0`` and ``|u_x| <= alpha``."""
        return self.kernels.stable_step(self.params, u, v)

    def loop_family(self) -> tuple[int, tuple[Any, ...], tuple[Any, ...]]:
        """``(code, prm, ws)`` of the model in the compiled loop (:mod:`grainflow.kernels.loop`)."""
        return self.kernels.family(self.params, self.scheme)

    def tendency(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, du: np.ndarray, dv: np.ndarray
    ) -> float:
        """Fill ``du``, ``dv`` with (1.2), (1.1); return the outflow rate over the left edge."""
        return self.kernels.tendency(self.params, u, v, f, du, dv)


def reference_tendency(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """(1.1)-(1.2) semi-discretised in NumPy; returns ``(du, dv, outflow_rate)``."""
    du = reference_exchange(u, v, dx, p)
    dv = np.zeros_like(v)
    dv[1:-1] = p.s * (v[2:] - v[1:-1]) / dx - du[1:-1] + f[1:-1]
    return du, dv, float(p.s * v[1])
