"""The slope ``G`` of the 2-D continuum models' exchange ``gamma*(alpha - G)*v``, compiled.

Two ways to take it (``[model] gradient``, :data:`NORM`, :data:`AXIS`):

``NORM`` (the default): ``G = |grad u|`` (8.6), and where ``u`` has a kink (a ridge, the apex
of a cone) the largest directional derivative ``max_s |D_s u|`` that the paper puts in place of
``|grad u|`` at such points (end of Section 8). Both are read as the steepest *downward*
directional derivative of a local reconstruction of ``u`` around the node:

* along each of the eight mesh directions ``d`` (four axes, spacing ``dx``; four diagonals,
  spacing ``sqrt(2)*dx``) the one-sided downward slope
  ``s_d = (u - u_d)/h_d + L(u - 2*u_d + u_2d, u_-d - 2*u + u_d)/(2*h_d)``: the upwind difference
  with the second-order correction of a limited one-sided derivative. ``L(a, b)`` is van Leer's
  harmonic mean ``2*a*b/(a + b)`` of the two second differences where they have the same sign
  and 0 where they do not (a kink); it is a smooth function of both, so the error of ``s_d``
  does not switch from one side of a grid axis to the other, as the upwind choice of the
  first-order difference, and a minmod choice of the smaller second difference, do. The
  correction is left out where the stencil leaves the table;
* in each of the eight octants between an axis direction ``a`` and a diagonal ``g`` the plane
  through the node with the downward slopes ``s_a``, ``s_g``: its steepest descent within the
  octant is ``sqrt(p**2 + q**2)`` with ``p = s_a``, ``q = sqrt(2)*s_g - s_a`` when that
  direction lies inside the octant (``0 <= q <= p``), otherwise the larger edge value
  ``max(s_a, s_g)``;
* ``G`` is the largest of these over the eight octants, and never less than the steepest
  first-order axis drop ``max_a (u - u_a)/dx``.

For a smooth ``u`` every octant's plane is the tangent plane to second order, so ``G =
|grad u| + O(dx**2)``, with an error that does not switch with the upwind side; on a ridge
along an axis or a diagonal, and on a face of a cone, ``G`` is the slope of the steeper face
(exactly ``alpha`` on the stationary pyramid's diagonal ridges, where the Rouy-Tourin norm
``sqrt(gx**2 + gy**2)`` of the first-order axis drops reads ``sqrt(2)*alpha``). The last bound
is what keeps (8.4): one forward Euler stage with ``dt*gamma*max v <= dx`` cannot lift a node
more than ``alpha*dx`` above a neighbour (docs/2d.md).

``AXIS``: ``G = max(gx, gy)``, the steepest first-order drop along the axes, the slope (8.4)
bounds and (8.1) deposits with: the continuum counterpart of the axis bound. Its stationary
pile on a round table is the diamond of the four-direction discrete model, not a cone.

**The table's edge.** Toward a sink (off the table) the slope is taken to where the edge is:
``u/(theta*h_d)``, with ``theta`` in ``(0, 1]`` the fraction of the link from the node to the
sink at which the table ends (``edges[d, k, i]``, :attr:`grainflow.grids.Grid2D.edges`; 1 when
the edge is at the sink node). With the edge at the sink nodes a round table's staircase of
sinks stands between 0 and ``dx`` outside the circle, by an amount that changes along the rim,
and the standing layer carries that ``O(dx)`` offset in along every ray: a pattern of valleys
the rolling layer collects into. Toward a wall there is no slope (the direction is ignored).
"""

from __future__ import annotations

import math
import textwrap

import numpy as np
from numba import njit

from grainflow.kernels.constants import SINK, WALL

__all__ = ["AXIS", "DIRECTIONS", "NORM", "SLOPE_IMPORTS", "SQRT2", "axis_drop", "edge_drop",
           "offsets", "slope", "slope_source"]

#: The two ways to take ``G`` (see the module notes).
NORM, AXIS = 0, 1

SQRT2 = math.sqrt(2.0)

#: The eight mesh directions ``(dk, di)`` (k along y, i along x), counter-clockwise from east:
#: E, NE, N, NW, W, SW, S, SE. Even entries are axes, odd ones diagonals.
DIRECTIONS = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
_DK = np.array([d[0] for d in DIRECTIONS], dtype=np.int64)
_DI = np.array([d[1] for d in DIRECTIONS], dtype=np.int64)


@njit(cache=True, inline="always")
def _edge_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, d: int
               ) -> float:
    kn, i_n = k + _DK[d], i + _DI[d]
    kind = kinds[kn, i_n]
    if kind == WALL:
        return -np.inf
    if kind == SINK:
        return u[k, i] / edges[d, k, i]
    return u[k, i] - u[kn, i_n]


@njit(cache=True)
def edge_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int, d: int
              ) -> float:
    """The first-order drop from node ``(k, i)`` toward direction ``d`` (an axis), per ``dx``
    of the link: ``u - u_d``, or ``u/theta`` toward a sink; ``-inf`` toward a wall."""
    return _edge_drop(u, kinds, edges, k, i, d)


@njit(cache=True, inline="always")
def axis_drop(u: np.ndarray, kinds: np.ndarray, edges: np.ndarray, k: int, i: int) -> float:
    """The steepest first-order axis drop at node ``(k, i)``, ``>= 0`` (``G`` of ``AXIS``
    times ``dx``, and a lower bound of ``G`` under ``NORM``)."""
    return max(0.0, _edge_drop(u, kinds, edges, k, i, 0), _edge_drop(u, kinds, edges, k, i, 2),
               _edge_drop(u, kinds, edges, k, i, 4), _edge_drop(u, kinds, edges, k, i, 6))


# The slope is source, written out with each direction's offsets as constants
# (slope_source), that the continuum models' kernels take as it is: numba compiles a stage with
# it in a few seconds, where the same stage made of small inlined functions over arrays of
# offsets took it most of a minute (numba copies a function's IR at each place it inlines it).

#: The first-order drop ``e{d}`` toward axis ``d`` (``u/theta`` toward a sink, ``-inf`` toward
#: a wall), from the node's ``c = u[k, i]``.
_AXIS_DROP = """\
kind = kinds[{k1}, {i1}]
if kind == WALL:
    e{d} = -np.inf
elif kind == SINK:
    e{d} = c / edges[{d}, k, i]
else:
    e{d} = c - u[{k1}, {i1}]
"""

#: The downward slope ``s{d}`` (times ``dx``) along direction ``d``: the upwind difference plus
#: half van Leer's harmonic mean of the two second differences (0 where their signs differ),
#: the correction left out where the stencil leaves the table; toward a sink ``u/(theta*h)``,
#: NaN toward a wall. An active node is never on the border, so the nodes two away along
#: ``d`` and one back exist.
_RAY = """\
kind = kinds[{k1}, {i1}]
if kind == WALL:
    s{d} = np.nan
elif kind == SINK:
    s{d} = c / (edges[{d}, k, i] * {h})
else:
    un = u[{k1}, {i1}]
    drop = c - un
    if kinds[{k2}, {i2}] == ACTIVE and kinds[{kb}, {ib}] == ACTIVE:
        la = c - 2.0 * un + u[{k2}, {i2}]
        lb = u[{kb}, {ib}] - 2.0 * c + un
        drop += 0.5 * (2.0 * la * lb / (la + lb) if la * lb > 0.0 else 0.0)
    s{d} = drop / {h}
"""

#: The steepest descent ``o{j}`` (times ``dx``) of the plane with downward slopes ``sa``
#: along an axis and ``sg`` along the diagonal beside it, within the octant between them.
_OCTANT = """\
if math.isnan({sa}):
    o{j} = 0.0 if math.isnan({sg}) else {sg}
elif math.isnan({sg}):
    o{j} = {sa}
else:
    q = SQRT2 * {sg} - {sa}
    if {sa} > 0.0 and 0.0 <= q <= {sa}:
        o{j} = math.sqrt({sa} * {sa} + q * q)
    else:
        o{j} = {sa} if {sa} > {sg} else {sg}
"""

#: The eight octants, ``(axis, diagonal)``, in the order their maxima are taken.
_OCTANTS = ((0, 1), (0, 7), (2, 1), (2, 3), (4, 3), (4, 5), (6, 5), (6, 7))


def _at(base: str, offset: int) -> str:
    return base if offset == 0 else f"{base} + {offset}" if offset > 0 else f"{base} - {-offset}"


def offsets(d: int) -> dict[str, str]:
    """The names in the templates of direction ``d`` of :data:`DIRECTIONS`: ``d``, its
    length ``h`` in units of ``dx`` and the indices of the nodes one along it (``k1, i1``), two
    along it (``k2, i2``) and one back (``kb, ib``) from node ``(k, i)``, as source."""
    dk, di = DIRECTIONS[d]
    return {"d": str(d), "h": "1.0" if d % 2 == 0 else "SQRT2",
            "k1": _at("k", dk), "i1": _at("i", di), "k2": _at("k", 2 * dk),
            "i2": _at("i", 2 * di), "kb": _at("k", -dk), "ib": _at("i", -di)}


def slope_source(target: str, indent: str) -> str:
    """The source that sets ``target`` to ``G`` at the active node ``(k, i)`` (see the module
    notes), ``>= 0``, from ``u, kinds, edges, dx, gradient``, each line after ``indent``.

    It also leaves ``c = u[k, i]`` and ``kind``, ``e*``, ``s*``, ``o*``, ``q``, ``un``,
    ``drop``, ``la``, ``lb`` set. The module that takes it imports ``math``, ``numpy as np``,
    ``ACTIVE``, ``SINK``, ``WALL``, ``AXIS`` and ``SQRT2``."""
    lines = ["c = u[k, i]"]
    for d in (0, 2, 4, 6):
        lines += _AXIS_DROP.format(**offsets(d)).splitlines()
    lines.append("g = max(0.0, e0, e2, e4, e6)")  # AXIS, and the floor of NORM
    lines.append("if gradient != AXIS:")
    inner: list[str] = []
    for d in range(8):
        inner += _RAY.format(**offsets(d)).splitlines()
    for j, (a, b) in enumerate(_OCTANTS):
        inner += _OCTANT.format(j=j, sa=f"s{a}", sg=f"s{b}").splitlines()
    inner.append("g = max(g, o0, o1, o2, o3)")
    inner.append("g = max(g, o4, o5, o6, o7)")
    lines += ["    " + line for line in inner]
    lines.append(f"{target} = g / dx")
    return textwrap.indent("\n".join(lines), indent) + "\n"


#: The imports of a module that takes :func:`slope_source`.
SLOPE_IMPORTS = """\
import math

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL, WALL
from grainflow.kernels.gradient2d import AXIS, SQRT2
"""


def _written_slope() -> object:
    from grainflow.kernels import written

    text = (f'"""``G`` of grainflow.kernels.gradient2d, written out (do not edit)."""\n\n'
            f"{SLOPE_IMPORTS}\n\n"
            '@njit(cache=True, inline="always")\n'
            "def slope(u, kinds, edges, k, i, dx, gradient):\n"
            f"{slope_source('out', '    ')}"
            "    return out\n")
    return written.load("slope2d", text).slope


#: ``slope(u, kinds, edges, k, i, dx, gradient)``: ``G`` at the active node ``(k, i)`` (see the
#: module notes), ``>= 0``; :func:`slope_source` as a function of its own, for a kernel that
#: calls it (the continuum models' kernels take the source itself).
slope = _written_slope()
