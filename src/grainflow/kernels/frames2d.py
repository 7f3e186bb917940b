"""Compiled diagnostics of one 2-D frame: one pass over the rows, in parallel, no temporaries.

NumPy would build ``u + v``, the differences along each axis and the masked copies, each a full
field (several hundred MB on a 4096^2 table, at the moment the run holds the most). Per-row
results are combined in row order, so the numbers do not depend on the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, WALL

__all__ = ["frame_2d"]


@njit(cache=True, parallel=True)
def frame_2d(u: np.ndarray, v: np.ndarray, kinds: np.ndarray,
             rows: np.ndarray) -> tuple[float, float, float, float]:
    """``(sum of u+v on the table, max(u+v), largest axis step |du|, nodes with u+v > 0)``.

    The sum and the count are over the table's (active) nodes, the maximum over every node; a
    step is taken between axis neighbours unless one of them is a wall (8.4) — toward a sink
    too. ``rows`` is scratch of shape ``(ny, 4)``.
    """
    ny, nx = u.shape
    for k in prange(ny):
        total = 0.0
        top = -np.inf
        step = 0.0
        count = 0.0
        for i in range(nx):
            h = u[k, i] + v[k, i]
            top = max(top, h)
            kind = kinds[k, i]
            if kind == ACTIVE:
                total += h
                if h > 0.0:
                    count += 1.0
            if kind == WALL:
                continue
            if i + 1 < nx and kinds[k, i + 1] != WALL:
                step = max(step, abs(u[k, i + 1] - u[k, i]))
            if k + 1 < ny and kinds[k + 1, i] != WALL:
                step = max(step, abs(u[k + 1, i] - u[k, i]))
        rows[k, 0] = total
        rows[k, 1] = top
        rows[k, 2] = step
        rows[k, 3] = count
    total, top, step, count = 0.0, -np.inf, 0.0, 0.0
    for k in range(ny):
        total += rows[k, 0]
        top = max(top, rows[k, 1])
        step = max(step, rows[k, 2])
        count += rows[k, 3]
    return total, top, step, count
