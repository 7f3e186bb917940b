"""Constants shared by the kernels, the grids and the models: one definition each.

``SINK``, ``ACTIVE`` and ``WALL`` are the kinds of the nodes of a 2-D table
(:class:`grainflow.grids.Grid2D`); ``TIE_RTOL`` is the tolerance under which two heights count
as level (``|u_a - u_b| <= TIE_RTOL*alpha*dx``), used by every comparison of heights, so that
ties do not flip with round-off.
"""

from __future__ import annotations

__all__ = ["ACTIVE", "SINK", "TIE_RTOL", "WALL"]

#: Node kinds of a 2-D table: off the table (outflow), on it, a wall.
SINK, ACTIVE, WALL = 0, 1, 2

#: Height differences below ``TIE_RTOL * alpha * dx`` count as ties (level).
TIE_RTOL = 1e-9
