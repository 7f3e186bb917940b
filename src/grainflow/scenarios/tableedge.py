"""Where a 2-D table given by an expression ends between its nodes.

A table mask says which nodes are on the table; the edge itself lies somewhere on each link
from a node on the table to a sink. When the table is an expression in ``x``, ``y``, the
expression says where: :func:`edge_fractions` bisects it along every such link (the eight
directions of :data:`grainflow.kernels.gradient2d.DIRECTIONS`). The continuum models take
their slopes toward a sink to that point (:mod:`grainflow.kernels.gradient2d`); a mask read
from a file has no such information, and its edge stays at the sink nodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.grids import ACTIVE, SINK, Grid2D
from grainflow.kernels.gradient2d import DIRECTIONS
from grainflow.scenarios.expressions import evaluate

__all__ = ["BISECTIONS", "MIN_FRACTION", "edge_fractions"]

#: Bisection steps along a link: the edge is placed to ``2**-BISECTIONS`` of the link.
BISECTIONS = 30

#: The smallest fraction used: an edge closer to a node is put at this fraction of the link,
#: so that a slope toward it stays at most ``1/MIN_FRACTION`` times the node's height per cell.
MIN_FRACTION = 0.05


def edge_fractions(text: str, grid: Grid2D, variables: dict[str, Any]) -> np.ndarray | None:
    """``edges[d, k, i]``: the fraction of the link from a table node toward a sink at which
    the table expression ``text`` turns false (1 elsewhere), or ``None`` if it cannot be
    evaluated between the nodes (the edge then stays at the sink nodes).

    ``variables`` are the expression's other variables (``L``). Links toward the outer border
    where the expression still holds keep the fraction 1: the border is the edge (8.3).
    """
    kinds = grid.kinds
    dx = grid.dx
    out = np.ones((8, *grid.shape))
    kk, ii = np.nonzero(kinds == ACTIVE)
    for d, (dk, di) in enumerate(DIRECTIONS):
        to_sink = kinds[kk + dk, ii + di] == SINK
        k, i = kk[to_sink], ii[to_sink]
        if k.size == 0:
            continue
        x0, y0 = grid.x[i], grid.y[k]
        try:
            outside = _holds(text, x0 + di * dx, y0 + dk * dx, variables) == 0.0
            lo, hi = np.zeros(k.size), np.ones(k.size)
            for _ in range(BISECTIONS):
                mid = 0.5 * (lo + hi)
                inside = _holds(text, x0 + mid * di * dx, y0 + mid * dk * dx, variables) != 0.0
                lo = np.where(inside, mid, lo)
                hi = np.where(inside, hi, mid)
        except ScenarioError:
            return None
        out[d, k, i] = np.where(outside, np.maximum(0.5 * (lo + hi), MIN_FRACTION), 1.0)
    return out


def _holds(text: str, x: np.ndarray, y: np.ndarray, variables: dict[str, Any]) -> np.ndarray:
    env = dict(variables)
    env.update(x=x, y=y)
    return evaluate(text, env, "[grid] table", shape=x.shape)
