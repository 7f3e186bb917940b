"""Compiled stage of the explicit SSP Runge-Kutta schemes that advance the continuum models.

One stage of a scheme in Shu-Osher form (:data:`grainflow.models.continuum.SCHEMES`) is
``y_k = a*y_0 + b*(y_{k-1} + dt*L(y_{k-1}))``, for both layers at once, in one pass over flat
views of the arrays. The output may be the same array as the previous stage.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ssp_stage"]


@njit(cache=True)
def ssp_stage(
    a: float,
    b: float,
    dt: float,
    u0: np.ndarray,
    v0: np.ndarray,
    cu: np.ndarray,
    cv: np.ndarray,
    du: np.ndarray,
    dv: np.ndarray,
    u_out: np.ndarray,
    v_out: np.ndarray,
) -> None:
    """``u_out = a*u0 + b*(cu + dt*du)`` and the same for ``v`` (1-D views of any fields)."""
    for i in range(u0.shape[0]):
        u_out[i] = a * u0[i] + b * (cu[i] + dt * du[i])
        v_out[i] = a * v0[i] + b * (cv[i] + dt * dv[i])
