"""The 2-D stencil kernels, written out for each stencil before numba compiles them.

A loop over the directions of a stencil, whose offsets sit in arrays, is several times slower
than the same loop written out with the offsets as constants (measured: 14 ms against 1.3 ms
for the steepest drop over four directions on 1024^2 nodes; the compiler unrolls neither for
16 directions). So each kernel is a template (:mod:`grainflow.kernels.stencil_templates`), and
:func:`load` writes it out for one stencil — every line that begins with ``@d`` once per
direction, every line that begins with ``@f`` once per forward direction, with the direction's
constants in place of the names in braces — into a module of its own in the per-user cache
folder, which it then imports (:mod:`grainflow.kernels.written`).
The arithmetic is that of the templates, operation for operation, whatever the stencil.

Lines that begin with ``@t`` are written out once per carrier (a direction that carries rolling
matter, :attr:`grainflow.kernels.stencil.Stencil.carriers`), and ``@f`` lines once per forward
carrier. A line ``@max top = g`` becomes ``top`` = the largest of ``g0``, ``g1``, ... over every
direction, taken as a tree of pairs; ``@tmax top = g`` the same over the carriers.

Names a ``@d`` line may use: ``{d}`` its index, ``{bit}`` its bit in the masks of open
directions, ``{dk}``, ``{di}`` its offsets, ``{h}`` its length in units of ``dx``, ``{back}``
and ``{backbit}`` the opposite direction, ``{row}`` and ``{col}`` where a stretch of a row
reads the neighbour through views of the rows about it (``{row}[j + {col}]``, the views
beginning two columns before the stretch), and ``{edge}``, ``{ek}``, ``{ei}``, ``{sign}`` where
the signed flux along it is kept (``edges[edge, k + ek, i + ei]``, negated for a backward
direction), ``{sinkbit}`` its bit in the masks when it is open and leads to a sink,
``{checkbit}`` the bit of the pairs whose slope a node checks (a forward direction's open bit;
a backward one's sink bit: a pair of active nodes is checked from its other end), ``{below}``
and ``{belowback}`` the bits below ``{bit}`` and ``{backbit}``; a ``@t`` line also ``{prev}``,
``{next}``, ``{prevbit}``, ``{nextbit}``, the carriers on either side by angle, and
``{prevrow}``, ``{prevcol}``, ``{previnvh}`` (and the same of ``next``) where they are read and
their ``1/h``. A ``@f`` line may use ``{e}`` (the forward carrier), ``{bit}``, ``{backbit}``,
``{dk}`` and ``{di}``. The header gives ``PAIR`` (whether matter is split between the two
carriers that bracket the steepest descent), ``PAIR_COS`` and ``PAIR_INV_S2`` (the cosine of
the angle between neighbouring carriers and ``1/sin**2`` of it), and ``OPEN_ALL``, the mask of
a node whose directions are all open and none leads to a sink: a node function called with it
where ``opn[k, i] == OPEN_ALL`` (most nodes) is compiled with the tests of its directions left
out (measured on 1025^2 nodes, one thread: the drops over the eight carriers and their largest,
13 ms against 4; the whole splitting coefficients, 21 against 16, before they were worked
out over stretches of rows as below; it now serves only the steepest drop of the deposit
where the estimates did not leave it, and of the estimates near the edges).

Where a kernel reads a stretch of a row away from the table's edges through views of the rows
about it (``{row}[j + {col}]``: every index is the loop's counter plus a constant of at least
0, which the compiler need not wrap around), in a loop without a branch, the compiler works on
several nodes at once: the splitting coefficients (:func:`_shares_run` of the templates, whose
second pass is node by node) of the 1024^2 pile of ``benchmarks/run.py`` at its 280th step,
one thread, took 10.8-11.2 ms against 19.4 node by node, the same to the last bit.
"""

from __future__ import annotations

import functools
from pathlib import Path
from types import ModuleType

from grainflow.kernels.stencil import PAIR_COS, SINK_SHIFT, stencil

__all__ = ["expand", "load", "module_source"]

_HEADER = '''"""Kernels of the {count}-direction stencil, written out by
grainflow.kernels.stencil_codegen (do not edit: regenerated from its templates)."""

import numpy as np
from numba import njit, prange

from grainflow.kernels.checks import (
    ENFORCE_MAX, ENFORCE_MONOTONE, ENFORCE_NONNEG, ENFORCE_SLOPE, MAX_HEIGHT, NEGATIVE,
    NONFINITE, OK, SLOPE, U_DECREASED,
)

ACTIVE, SINK = {active}, {sink}
TIE_RTOL = {tie!r}
LIMITER_SWEEPS = {sweeps}
SINK_SHIFT = {sink_shift}
PAIR = {pair}
PAIR_COS = {pair_cos!r}
PAIR_INV_S2 = {pair_inv_s2!r}
OPEN_ALL = np.uint32({open_all})  # every direction open, none toward a sink
'''


#: The names of the rows ``k - 2`` to ``k + 2`` where a template reads a stretch of a row
#: through views of the rows about it (``{row}``).
_ROWS = {-2: "rm2", -1: "rm1", 0: "r0", 1: "rp1", 2: "rp2"}


def _directions(count: int) -> list[dict[str, str]]:
    st = stencil(count)
    out = []
    for d in range(count):
        back = (d + st.half) % count
        forward = d < st.half
        out.append({
            "d": str(d), "bit": str(1 << d), "dk": str(int(st.dk[d])), "di": str(int(st.di[d])),
            "h": repr(float(st.h[d])), "invh": repr(1.0 / float(st.h[d])),
            "back": str(back), "backbit": str(1 << back),
            "edge": str(d if forward else d - st.half),
            "ek": "0" if forward else str(int(st.dk[d])),
            "ei": "0" if forward else str(int(st.di[d])),
            "sign": "" if forward else "-",
            "sinkbit": str(1 << (d + SINK_SHIFT)),
            "checkbit": str(1 << d) if forward else str(1 << (d + SINK_SHIFT)),
            "below": str((1 << d) - 1), "belowback": str((1 << back) - 1),
            "prev": str(st.prev[d]), "next": str(st.next[d]),
            "prevbit": str(1 << st.prev[d]) if st.prev[d] >= 0 else "0",
            "nextbit": str(1 << st.next[d]) if st.next[d] >= 0 else "0",
            "row": _ROWS[int(st.dk[d])], "col": str(int(st.di[d]) + 2),
        })
    for d in range(count):  # where the carriers on either side are read (itself for none)
        for side in ("prev", "next"):
            e = getattr(st, side)[d]
            e = d if e < 0 else e
            out[d].update({f"{side}row": out[e]["row"], f"{side}col": out[e]["col"],
                           f"{side}invh": out[e]["invh"]})
    return out


def _tree_max(line: str, names: list[str]) -> str:
    """``@max top = g`` (or ``@tmax``) as ``top = max(max(g0, g1), max(g2, g3))`` over the
    directions ``names``: a tree, so that the maxima do not wait on each other one after the
    other (the largest of the same numbers, whatever the order)."""
    indent = line[: len(line) - len(line.lstrip())]
    target, prefix = (s.strip() for s in line.lstrip().split(" ", 1)[1].split("="))
    terms = [f"{prefix}{d}" for d in names]
    while len(terms) > 1:
        pairs = zip(terms[::2], terms[1::2], strict=False)  # an odd one out waits a round
        terms = [f"max({a}, {b})" for a, b in pairs] + ([terms[-1]] if len(terms) % 2 else [])
    return f"{indent}{target} = {terms[0]}"


def expand(template: str, count: int) -> str:
    """``template`` with its ``@d`` and ``@f`` lines written out for the stencil of ``count``."""
    dirs = _directions(count)
    st = stencil(count)
    half = count // 2
    carriers = [dirs[d] for d in st.carriers]
    forward = [{"e": str(e), "bit": str(1 << e), "backbit": str(1 << (e + half)),
                "dk": dirs[e]["dk"], "di": dirs[e]["di"]} for e in st.forward_carriers]
    lines = template.splitlines()
    out: list[str] = []
    k = 0
    while k < len(lines):
        stripped = lines[k].lstrip()
        tag = stripped[:3]
        if stripped.startswith(("@max ", "@tmax ")):
            names = dirs if stripped.startswith("@max ") else carriers
            out.append(_tree_max(lines[k], [d["d"] for d in names]))
            k += 1
            continue
        if tag not in ("@d ", "@f ", "@t "):
            out.append(lines[k])
            k += 1
            continue
        block = []
        while k < len(lines) and lines[k].lstrip()[:3] == tag:
            line = lines[k]
            indent = line[: len(line) - len(line.lstrip())]
            block.append(indent + line.lstrip()[3:])
            k += 1
        for values in {"@d ": dirs, "@t ": carriers, "@f ": forward}[tag]:
            out.extend(line.format(**values) for line in block)
    return "\n".join(out) + "\n"


def module_source(count: int) -> str:
    """The source of the kernels of the stencil of ``count`` directions."""
    from grainflow.kernels import stencil_templates as t
    from grainflow.kernels.constants import ACTIVE, SINK, TIE_RTOL

    head = _HEADER.format(count=count, active=ACTIVE, sink=SINK, sweeps=t.LIMITER_SWEEPS,
                         tie=TIE_RTOL, sink_shift=SINK_SHIFT, pair=stencil(count).paired,
                         pair_cos=PAIR_COS, pair_inv_s2=1.0 / (1.0 - PAIR_COS * PAIR_COS),
                         open_all=(1 << count) - 1)
    return head + "\n\n" + "\n\n".join(expand(body, count) for body in t.TEMPLATES)


@functools.cache
def load(count: int) -> ModuleType:
    """The kernels of the stencil of ``count`` directions, written out and imported once
    (:func:`grainflow.kernels.written.load`)."""
    from grainflow.kernels import written

    return written.load(f"stencil{count}", module_source(count))


def path_of(count: int) -> Path:
    """Where :func:`load` keeps the module of the stencil of ``count`` directions."""
    return Path(load(count).__file__ or "")
