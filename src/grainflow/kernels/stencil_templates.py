"""Templates of the 2-D stencil kernels, written out per stencil by
:mod:`grainflow.kernels.stencil_codegen`.

Each template is the source of compiled functions. Lines that begin with ``@d`` are written out
once per direction of the stencil, lines that begin with ``@f`` once per forward direction; the
rest is taken as it is.

Notation. Arrays are indexed ``[k, i]``; ``kinds`` marks sinks, active nodes and walls
(:mod:`grainflow.kernels.constants`), ``opn`` the open directions of every active node as bits,
and above them (``SINK_SHIFT``) the open directions that lead to a sink
(:mod:`grainflow.kernels.stencil`): the kernels read the kinds of a node, never of its
neighbours. For a direction ``d`` of length ``h_d*dx`` the *reduced
drop* is ``g_d = (u - u_nb)/h_d``, so the slope is ``g_d/dx``; a neighbour is lower when ``g_d``
exceeds ``eps = TIE_RTOL*alpha*dx``. With the four axis directions everything reduces to
Section 8.

- How a node splits its rolling matter over the carriers (``@t``: all of 4 or 8 directions,
  the axes and diagonals of 16, :mod:`grainflow.kernels.stencil`). Among its lower carriers,
  ``m`` are within ``eps`` of the largest ``g``. With four directions (Section 8) each of the
  ``m`` gets ``r = 1/m``. With 8 or 16 (``PAIR``), where ``m = 1``, or ``m = 2`` and the two are
  neighbours, the matter is split between the steepest carrier ``d1`` (drop ``g1``, the first
  of the ``m``) and the steeper carrier beside it, ``d2`` (``g2``), 45 degrees apart, if
  ``g2 > cos(45)*g1``: on a plane the two drops are the gradient's components along the two
  directions, and ``a1 = (g1 - g2*cos)/sin**2``, ``a2 = (g2 - g1*cos)/sin**2`` are the
  gradient's coordinates in the basis of the two (times ``dx``), so that sending ``a_d`` along
  ``d`` moves the matter at ``beta*|grad u|`` straight down (where all of it goes along the
  steepest direction it drifts sideways by up to 0.35 of that); ``r_d = a_d/g_d``. Otherwise
  (a peak, a ridge, a saddle: ``m >= 3`` or two steepest apart) each of the ``m`` gets ``1/m``.
- The mass-conserving variant (``deposit_rate``, ``step_conservative``): every node deposits
  ``gamma*dt*(alpha - s)*v`` (``s`` the steepest slope over every direction, 0 with no lower
  neighbour) and sends ``q_d = dt*beta*r_d*min(g_d, alpha*dx)*v*/(h_d*dx**2)`` along each
  carrier it sends to (split: ``dt*beta*a_d*min(1, alpha*dx/g1)*v*/(h_d*dx**2)``; either way
  the sum is at most ``dt*beta*alpha*v*/dx``). Matter crosses a segment
  only from its higher end to its lower one, so one signed number per segment holds it:
  ``edges[e, k, i]`` is what goes from ``(k, i)`` along the forward carrier ``e`` (negative:
  the other way). Without a source the inflow limiter scales all inflows of a node about to
  rise above ``bound`` by one factor, in Jacobi sweeps (the factors kept in ``v_new``
  meanwhile); ``step_conservative`` returns the outflow, or ``-1.0`` if the limiter did not
  settle in ``LIMITER_SWEEPS`` sweeps.
- The paper's model (``deposit``, ``shares``, ``step_paper``, ``rate_paper``; its template is
  :data:`grainflow.kernels.stencil_paper.ADVECTIVE`): (8.1) with the
  full conversion of a flat node or cavity capped at ``min_d (u_d + alpha*h_d*dx)``; the
  splitting coefficients of every node as the bits of the carriers it sends to and their
  shares (``share[0]`` toward the lower bit, ``share[1]`` the higher); (8.2)
  ``v <- v* + dt*beta*sum_d r_d*(rise_d/(h_d*dx))*(v*_d - v*)/(h_d*dx)`` over
  the higher carriers in the new layer, ``v <- 0`` at a peak, ``v*`` kept on a flat; and the
  transport rate of the state for the step bound, on the two estimates of the new layer
  (:mod:`grainflow.kernels.rates`).
- ``check_stencil``: the stepper's check of a tentative step (:mod:`grainflow.kernels.checks`)
  with the slope bound along every direction, each pair of nodes once.

Every pass is a loop over rows in parallel; a pass only reads what earlier passes wrote and
every entry has one writer, so the results do not depend on the threads. No kernel allocates.
Most passes hand each row to a serial function of its own (``_transport_row``, ...), so that
numba's parallel transformation works on a loop of one call rather than on the written-out
stencil: the kernels of 16 directions compile in about two thirds of the time and run as fast
(docs/performance.md). The conservative update and the check keep their body in the parallel
loop: there numba tells the compiler that the arrays do not overlap, which a function of its own
is not told, and as row functions they ran 1.1 and 2.3 times slower.
"""

from __future__ import annotations

import re
import textwrap

from grainflow.kernels.stencil_paper import ADVECTIVE

__all__ = ["LIMITER_SWEEPS", "TEMPLATES"]

#: Sweeps of the conservative variant's inflow limiter before a step is declared invalid.
LIMITER_SWEEPS = 64


#: Where a template has ``#PAIR``: whether a node's matter is split between two carriers
#: (``pair``), its steepest carrier's drop and bit (``top1``, ``b1``) and the steeper carrier
#: beside it (``top2``, ``b2``); from the drops ``g{d}`` of the carriers, the largest ``top``,
#: ``cut = top - eps`` and the number ``steep`` of carriers within ``eps`` of it.
_PAIR = '''
            pair = False
            top1 = 0.0
            top2 = 0.0
            b1 = 0
            b2 = 0
            if PAIR and steep <= 2:  # the steepest carrier, and the steeper one beside it
                found = False
                @t if not found and g{d} > eps and g{d} >= cut:
                @t     found = True
                @t     top1 = g{d}
                @t     b1 = {bit}
                @t     if g{next} >= g{prev}:
                @t         top2 = g{next}
                @t         b2 = {nextbit}
                @t     else:
                @t         top2 = g{prev}
                @t         b2 = {prevbit}
                pair = top2 > eps and top2 > top1 * PAIR_COS and (steep == 1 or top2 >= cut)
'''

#: Where a template has ``#STEEPEST`` (in a loop over the nodes ``i`` of row ``k``): a node
#: that is not active keeps its ``u`` and rolls nothing; an active one has its open directions
#: ``m``, its ``c = u``, the reduced drops ``g{d}`` toward every open neighbour and the largest
#: ``top``.
_STEEPEST = '''
        if kinds[k, i] != ACTIVE:
            u_new[k, i] = u[k, i]
            vs[k, i] = 0.0
            continue
        m = opn[k, i]
        c = u[k, i]
        @d g{d} = (c - u[k + {dk}, i + {di}]) * {invh} if m & {bit} else -np.inf
        @max top = g
'''

#: Where a template has ``#CARRIERS`` (in a loop over the nodes ``i`` of row ``k`` of ``u``,
#: with the node's open directions in ``m``): an active node that has a lower carrier, its
#: ``c = u``, the reduced drops ``g{d}`` toward its open carriers, the largest ``top``,
#: ``cut = top - eps`` and the number ``steep`` of carriers within ``eps`` of it; any other
#: node is skipped.
_CARRIERS = '''
        if kinds[k, i] != ACTIVE:
            continue
        c = u[k, i]
        @t g{d} = (c - u[k + {dk}, i + {di}]) * {invh} if m & {bit} else -np.inf
        @tmax top = g
        if top <= eps:
            continue
        cut = top - eps
        steep = 0
        @t if g{d} > eps and g{d} >= cut:
        @t     steep += 1
'''

_CONSERVATIVE = '''
@njit(cache=True)
def _deposit_rate_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, k):
    """Row ``k`` of :func:`deposit_rate`."""
    nx = u.shape[1]
    for i in range(nx):
        if v[k, i] == 0.0:  # nothing to deposit: u + du = u, v* = 0 (but for a zero's sign)
            u_new[k, i] = u[k, i]
            vs[k, i] = 0.0
            continue
        #STEEPEST
        slope = min(top / dx, alpha) if top > eps else 0.0
        du = gamma * dt * (alpha - slope) * v[k, i]
        u_new[k, i] = u[k, i] + du
        vs[k, i] = v[k, i] - du


@njit(cache=True, parallel=True)
def deposit_rate(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs):
    """(8.1) at a finite rate: gamma*dt*(alpha - s)*v, s = 0 with no lower neighbour."""
    ny = u.shape[0]
    for k in prange(ny):
        _deposit_rate_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, np.int64(k))


@njit(cache=True, inline="always")
def _in_out(edges, m, k, i):
    """(inflow, outflow) of node (k, i) over its open segments."""
    inflow = 0.0
    out = 0.0
    @f if m & {bit}:
    @f     q = edges[{e}, k, i]
    @f     out += max(q, 0.0)
    @f     inflow += max(-q, 0.0)
    @f if m & {backbit}:
    @f     q = edges[{e}, k - {dk}, i - {di}]
    @f     inflow += max(q, 0.0)
    @f     out += max(-q, 0.0)
    return inflow, out


@njit(cache=True)
def _transport_row(u, vs, kinds, opn, eps, rate, cap, edges, k):
    """Row ``k`` of the transport of :func:`step_conservative`: the signed flux along every
    segment its nodes send along."""
    nx = u.shape[1]
    for i in range(nx):
        if vs[k, i] == 0.0:
            continue  # it sends nothing (the fluxes were set to 0)
        m = opn[k, i]
        #CARRIERS
        #PAIR
        base = rate * vs[k, i]
        if pair:
            scale = min(1.0, cap / top1)
            a1 = (top1 - top2 * PAIR_COS) * PAIR_INV_S2 * scale
            a2 = (top2 - top1 * PAIR_COS) * PAIR_INV_S2 * scale
            @t if {bit} == b1:
            @t     edges[{edge}, k + {ek}, i + {ei}] = {sign}(base * a1 * {invh})
            @t elif {bit} == b2:
            @t     edges[{edge}, k + {ek}, i + {ei}] = {sign}(base * a2 * {invh})
            continue
        base = base / steep
        @t if g{d} > eps and g{d} >= cut:
        @t     edges[{edge}, k + {ek}, i + {ei}] = {sign}(base * min(g{d}, cap) * {invh})


@njit(cache=True)
def _limit_row(u_new, vs, kinds, opn, edges, bound, slack, v_new, k):
    """Row ``k`` of a sweep of the inflow limiter: the factors of its nodes in ``v_new``; how
    many are below 1."""
    nx = u_new.shape[1]
    row_bad = 0
    for i in range(nx):
        v_new[k, i] = 1.0
        if kinds[k, i] != ACTIVE:
            continue
        inflow, out = _in_out(edges, opn[k, i], k, i)
        if inflow <= 0.0:
            continue
        after = u_new[k, i] + vs[k, i] - out + inflow
        if after > bound + slack:
            v_new[k, i] = max(0.0, (bound - after + inflow) / inflow)
            row_bad += 1
    return row_bad


@njit(cache=True)
def _scale_row(v_new, opn, edges, k):
    """Row ``k`` of a sweep of the inflow limiter: its nodes' inflows scaled by their factors."""
    nx = v_new.shape[1]
    for i in range(nx):
        t = v_new[k, i]
        if t < 1.0:
            m = opn[k, i]
            @f if m & {bit} and edges[{e}, k, i] < 0.0:
            @f     edges[{e}, k, i] *= t
            @f if m & {backbit} and edges[{e}, k - {dk}, i - {di}] > 0.0:
            @f     edges[{e}, k - {dk}, i - {di}] *= t


@njit(cache=True, parallel=True)
def step_conservative(u, v, f, kinds, opn, dt, dx, alpha, beta, gamma, bound, u_new, v_new,
                      vs, edges, row_out):
    """One step of the mass-conserving variant; the outflow, or -1.0 if the limiter fails.
    ``row_out`` holds two numbers per row (``2*ny``)."""
    ny, nx = u.shape
    half = edges.shape[0]
    eps = TIE_RTOL * alpha * dx
    deposit_rate(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs)
    c = dt * beta / (dx * dx)
    cap = alpha * dx
    for k in prange(ny):
        for e in range(half):
            for i in range(nx):
                edges[e, k, i] = 0.0
    for k in prange(ny):
        _transport_row(u_new, vs, kinds, opn, eps, c, cap, edges, np.int64(k))
    limited = bound < np.inf
    slack = 1e-14 * bound if limited else 0.0
    # the update; with a bound, it also counts the nodes the limiter would scale (its test):
    # only if there are some do the limiter's sweeps run, and the update is made again
    total_out = 0.0
    for attempt in range(2):
        count = limited and attempt == 0
        for k in prange(ny):
            out_row = 0.0
            row_bad = 0
            for i in range(nx):
                if kinds[k, i] != ACTIVE:
                    v_new[k, i] = 0.0
                    continue
                m = opn[k, i]
                inflow, out = _in_out(edges, m, k, i)
                v_new[k, i] = vs[k, i] - out + inflow + dt * f[k, i]
                if (count and inflow > 0.0
                        and u_new[k, i] + vs[k, i] - out + inflow > bound + slack):
                    row_bad += 1
                @t if m & {sinkbit}:
                @t     out_row += max({sign}edges[{edge}, k + {ek}, i + {ei}], 0.0)
            row_out[k] = out_row
            row_out[ny + k] = row_bad
        total_out = 0.0
        over = 0.0
        for k in range(ny):
            total_out += row_out[k]
            over += row_out[ny + k]
        if over == 0.0:
            break
        settled = False
        for _sweep in range(LIMITER_SWEEPS):
            bad = 0
            for k in prange(ny):
                bad += _limit_row(u_new, vs, kinds, opn, edges, bound, slack, v_new,
                                  np.int64(k))
            if bad == 0:
                settled = True
                break
            for k in prange(ny):
                _scale_row(v_new, opn, edges, np.int64(k))
        if not settled:
            return -1.0
    return total_out * dx * dx
'''


_CHECK = '''
@njit(cache=True)
def _node(u, u_new, v_new, kinds, opn, k, i, slope_bound, max_bound, tol, enforce, dx):
    """Code and value of the first property node (k, i) breaks (OK if none). Called on the
    slow path only (a row that breaks a property, and the node found there), so it is a
    function of its own: inlined, numba compiled it twice into the check, 4-5 s more for 16
    directions (docs/performance.md, "The first run")."""
    un = u_new[k, i]
    vn = v_new[k, i]
    if vn < 0.0 and vn >= -tol:
        vn = 0.0
    if enforce & ENFORCE_NONNEG and (un < -tol or vn < -tol):
        return NEGATIVE, min(un, vn)
    if enforce & ENFORCE_MONOTONE and un < u[k, i] - tol:
        return U_DECREASED, un - u[k, i]
    if enforce & ENFORCE_MAX and un + vn > max_bound + tol:
        return MAX_HEIGHT, un + vn
    if enforce & ENFORCE_SLOPE:
        m = opn[k, i]
        @d if m & {checkbit}:
        @d     diff = abs(un - u_new[k + {dk}, i + {di}])
        @d     if diff > slope_bound * {h} + tol:
        @d         return SLOPE, diff / ({h} * dx)
    return OK, 0.0


@njit(cache=True, inline="always")
def _breaks(u, u_new, opn, k, i, un, vn, slope_bound, max_bound, tol, enforce):
    """Whether active node (k, i), its new layers ``un``, ``vn`` (round-off negatives of ``vn``
    set to zero), breaks a property: :func:`_node` is not OK, without its early returns."""
    bad = (bool(enforce & ENFORCE_NONNEG) & ((un < -tol) | (vn < -tol))
           | bool(enforce & ENFORCE_MONOTONE) & (un < u[k, i] - tol)
           | bool(enforce & ENFORCE_MAX) & (un + vn > max_bound + tol))
    if enforce & ENFORCE_SLOPE:
        m = opn[k, i]
        @d if m & {checkbit}:
        @d     bad |= abs(un - u_new[k + {dk}, i + {di}]) > slope_bound * {h} + tol
    return bad


@njit(cache=True)
def _first_in_row(u, u_new, v_new, kinds, opn, k, slope_bound, max_bound, tol, enforce, dx):
    """(first non-finite node, first active node that breaks a property) of row k as flat
    indices, ``size`` for none: the slow path, taken by a row whose pass found either."""
    ny, nx = u.shape
    size = ny * nx
    nonfinite = size
    bad = size
    for i in range(nx):
        if not (np.isfinite(u_new[k, i]) and np.isfinite(v_new[k, i])):
            nonfinite = min(nonfinite, k * nx + i)
        elif bad == size and kinds[k, i] == ACTIVE:
            code, _value = _node(u, u_new, v_new, kinds, opn, k, i, slope_bound, max_bound,
                                 tol, enforce, dx)
            if code != OK:
                bad = k * nx + i
    return nonfinite, bad


@njit(cache=True, parallel=True)
def check_stencil(u, v, u_new, v_new, dx, alpha, max_bound, tol, enforce, info, kinds, opn):
    """The stepper's check of a tentative step, the slope bound along every direction."""
    ny, nx = u.shape
    size = ny * nx
    slope_bound = alpha * (1.0 + TIE_RTOL) * dx
    du_max = 0.0
    dv_max = 0.0
    top = 0.0
    vmax = 0.0
    first_nonfinite = size
    first_bad = size
    for k in prange(ny):
        finite = 0.0  # stays 0 unless a value of the row is NaN or infinite
        broken = False
        for i in range(nx):
            un = u_new[k, i]
            vn = v_new[k, i]
            finite += (un - un) + (vn - vn)
            if vn < 0.0 and vn >= -tol:
                vn = 0.0
                v_new[k, i] = 0.0
            du_max = max(du_max, abs(un - u[k, i]))
            dv_max = max(dv_max, abs(vn - v[k, i]))
            top = max(top, un + vn)
            vmax = max(vmax, vn)
            if kinds[k, i] == ACTIVE:
                broken |= _breaks(u, u_new, opn, k, i, un, vn, slope_bound, max_bound, tol,
                                  enforce)
        if broken or finite != 0.0:  # the row again, node by node: which one, and why
            nonfinite, bad = _first_in_row(u, u_new, v_new, kinds, opn, np.int64(k),
                                           slope_bound, max_bound, tol, enforce, dx)
            first_nonfinite = min(first_nonfinite, nonfinite)
            first_bad = min(first_bad, bad)
    if first_nonfinite < size:
        k, i = first_nonfinite // nx, first_nonfinite % nx
        info[0] = first_nonfinite
        info[1] = u_new[k, i] if not np.isfinite(u_new[k, i]) else v_new[k, i]
        return NONFINITE
    code = OK
    where = -1
    value = 0.0
    if first_bad < size:
        k, i = first_bad // nx, first_bad % nx
        code, value = _node(u, u_new, v_new, kinds, opn, k, i, slope_bound, max_bound, tol,
                            enforce, dx)
        where = first_bad
    info[0] = where
    info[1] = value
    info[2] = du_max
    info[3] = dv_max
    info[4] = top
    info[5] = vmax
    return code
'''

_SNIPPETS = {"PAIR": _PAIR, "STEEPEST": _STEEPEST, "CARRIERS": _CARRIERS}


def _fill(template: str) -> str:
    """``template`` with each ``#NAME`` line replaced by its snippet, at the line's indent."""
    return re.sub(r"^( *)#([A-Z]+)\n", lambda m: textwrap.indent(
        textwrap.dedent(_SNIPPETS[m[2]].lstrip("\n")), m[1]), template, flags=re.MULTILINE)


#: Every template, in the order they are written out.
TEMPLATES: tuple[str, ...] = tuple(_fill(t) for t in (_CONSERVATIVE, ADVECTIVE, _CHECK))
