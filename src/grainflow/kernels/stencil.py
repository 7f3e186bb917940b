"""The direction stencils of the 2-D discrete models: 4, 8 or 16 directions on a square mesh.

Section 8 moves matter between the four axis neighbours of a node. grainflow also offers 8
directions (the axes and the diagonals) and 16 (those and the eight knight's moves), so that a
pile can be bounded by ``alpha`` in more directions than the axes. Direction ``d`` goes from
node ``(k, i)`` to ``(k + dk[d], i + di[d])`` over the distance ``h[d]*dx`` (1, sqrt(2) or
sqrt(5)). The first half of the directions are the *forward* ones; direction ``d + D/2`` is the
opposite of ``d``.

A direction is *open* from an active node when its target lies in the array, is not a wall, and
(for a diagonal or a knight's move) both cells its segment passes between are on the table
(active): matter never jumps over a wall, a gap in the table or a corner of either. Openness is
symmetric (the two ends of a segment see the same cells between them), so a pair of nodes is
either joined both ways or not at all. The open directions of every node are one bit mask per
node, computed once per table (:func:`open_directions`); bit ``d`` says that direction ``d`` is
open, bit ``d + 16`` that it is open and leads to a sink (where the kernels count outflow and
take the slope of a pair from its active end), so that the kernels need not read the kinds of
the neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from grainflow.kernels.constants import ACTIVE, SINK, WALL

__all__ = ["DIRECTIONS", "PAIR_COS", "SINK_SHIFT", "Stencil", "open_directions", "stencil"]

#: The direction counts a 2-D discrete model accepts.
DIRECTIONS = (4, 8, 16)

#: Bit ``d + SINK_SHIFT`` of a node's mask: direction ``d`` is open and leads to a sink.
SINK_SHIFT = 16

#: The cosine of the angle between two neighbouring carriers of 8 or 16 directions (45 degrees).
PAIR_COS = float(np.sqrt(0.5))

_FORWARD = {
    4: ((0, 1), (1, 0)),
    8: ((0, 1), (1, 0), (1, 1), (1, -1)),
    16: ((0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2)),
}


@dataclass(frozen=True)
class Stencil:
    """Offsets and lengths of the directions of a stencil (see the module notes).

    Attributes
    ----------
    count
        Number of directions ``D`` (4, 8 or 16).
    dk, di
        Row and column offsets, ``int64[D]``; ``d + D//2`` is the opposite of ``d``.
    h
        Length of each direction in units of ``dx``, ``float64[D]``.
    carriers
        The directions that carry rolling matter, in index order (all of 4 or 8; the axes and
        diagonals of 16).
    prev, next
        For a carrier, the carriers on either side of it by angle (counter-clockwise ``next``);
        ``-1`` for a direction that carries nothing.
    """

    count: int
    dk: np.ndarray
    di: np.ndarray
    h: np.ndarray
    carriers: tuple[int, ...]
    prev: tuple[int, ...]
    next: tuple[int, ...]

    @property
    def half(self) -> int:
        """Number of forward directions, ``D // 2``."""
        return self.count // 2

    @property
    def paired(self) -> bool:
        """Whether a node's matter is split between the two carriers that bracket its steepest
        descent (8 and 16 directions), rather than shared equally by its steepest ones (4)."""
        return self.count > 4

    @property
    def forward_carriers(self) -> tuple[int, ...]:
        """The forward carriers: one signed flux per segment along each (``edges[e]``)."""
        return tuple(d for d in self.carriers if d < self.half)


def stencil(count: int) -> Stencil:
    """The stencil of ``count`` directions (4: the axes of (8.1)-(8.4); 8: and the diagonals;
    16: and the knight's moves)."""
    if count not in _FORWARD:
        raise ValueError(f"directions must be one of {DIRECTIONS}, got {count!r}")
    fwd = _FORWARD[count]
    offsets = [*fwd, *((-a, -b) for a, b in fwd)]
    dk = np.array([a for a, _ in offsets], dtype=np.int64)
    di = np.array([b for _, b in offsets], dtype=np.int64)
    h = np.sqrt((dk * dk + di * di).astype(np.float64))
    for a in (dk, di, h):
        a.flags.writeable = False
    carriers = tuple(d for d in range(count) if max(abs(int(dk[d])), abs(int(di[d]))) == 1)
    ring = sorted(carriers, key=lambda d: float(np.arctan2(dk[d], di[d])) % (2 * np.pi))
    prev, nxt = [-1] * count, [-1] * count
    for j, d in enumerate(ring):
        prev[d], nxt[d] = ring[j - 1], ring[(j + 1) % len(ring)]
    return Stencil(count, dk, di, h, carriers, tuple(prev), tuple(nxt))


@njit(cache=True)
def _open_mask(kinds: np.ndarray, dk: np.ndarray, di: np.ndarray, out: np.ndarray) -> None:
    ny, nx = kinds.shape
    for k in range(ny):
        for i in range(nx):
            bits = 0
            if kinds[k, i] == ACTIVE:
                for d in range(dk.shape[0]):
                    a, b = dk[d], di[d]
                    kk, ii = k + a, i + b
                    if kk < 0 or kk >= ny or ii < 0 or ii >= nx or kinds[kk, ii] == WALL:
                        continue
                    ok = True
                    if a != 0 and b != 0:  # the two cells the segment passes between
                        if abs(a) == 1 and abs(b) == 1:
                            c1k, c1i, c2k, c2i = k + a, i, k, i + b
                        elif abs(b) == 2:
                            c1k, c1i, c2k, c2i = k, i + b // 2, k + a, i + b // 2
                        else:
                            c1k, c1i, c2k, c2i = k + a // 2, i, k + a // 2, i + b
                        ok = kinds[c1k, c1i] == ACTIVE and kinds[c2k, c2i] == ACTIVE
                    if ok:
                        bits |= 1 << d
                        if kinds[kk, ii] == SINK:
                            bits |= 1 << (d + SINK_SHIFT)
            out[k, i] = bits


def open_directions(kinds: np.ndarray, st: Stencil) -> np.ndarray:
    """Bit mask of the open directions of every node (zero off the table), ``uint32``: bit
    ``d`` for an open direction ``d``, and bit ``d + SINK_SHIFT`` too where it leads to a sink."""
    out = np.zeros(kinds.shape, dtype=np.uint32)
    _open_mask(np.ascontiguousarray(kinds), st.dk, st.di, out)
    out.flags.writeable = False
    return out
