"""The template of the paper model's kernels on a stencil of 4, 8 or 16 directions, written
out per stencil by :mod:`grainflow.kernels.stencil_codegen` with the other templates of
:mod:`grainflow.kernels.stencil_templates` (whose docstring gives the notation and the ``@d``,
``@t``, ``#CARRIERS`` ... lines).

The deposit (8.1) with the full conversion of a flat node or cavity capped at the critical
angle (``deposit``, and the step rate's two estimates in one pass, ``estimates``); the
splitting coefficients of every node as the bits of the carriers it sends to and their shares
(``shares``; away from the table's edges in two passes over a stretch of a row, the first
without a branch: ``_shares_run``); the transport (8.2), upwind from the higher carriers of the
new layer (``step_paper``); and the transport rate of the state for the step bound
(``rate_paper``). The deposit records each row's span of nodes where ``v != 0``: the splitting
coefficients and the transport are worked out only near them, where they can move something.
"""

from __future__ import annotations

__all__ = ["ADVECTIVE"]

#: The paper model's kernels (see the module docstring).
ADVECTIVE = '''
@njit(cache=True, inline="always")
def _node_shares(u, kinds, m, eps, k, i):
    """The splitting coefficients of node ``(k, i)`` of open directions ``m``: the bits of the
    carriers it sends to, and the shares toward the lower and the higher bit of two (0, 0.0,
    0.0: it sends none)."""
    for _node in range(1):  # one pass: the prologue's ``continue`` skips to the end
        #CARRIERS
        #PAIR
        if pair:
            r1 = (top1 - top2 * PAIR_COS) * PAIR_INV_S2 / top1
            r2 = (top2 - top1 * PAIR_COS) * PAIR_INV_S2 / top2
            return b1 | b2, (r1 if b1 < b2 else r2), (r2 if b1 < b2 else r1)
        bits = 0
        @t if g{d} > eps and g{d} >= cut:
        @t     bits |= {bit}
        return bits, 1.0 / steep, 1.0 / steep
    return 0, 0.0, 0.0


@njit(cache=True, inline="always")
def _stretch(u, k, lo, hi):
    """The nodes ``(a, b)`` of ``lo`` to ``hi`` of row ``k`` at least two rows and columns from
    the table's edges, where a kernel reads the neighbours through views of the rows about the
    row (its ``{row}[j + {col}]``); ``(hi + 1, hi)`` for none."""
    ny, nx = u.shape
    a = max(lo, 2)
    b = min(hi, nx - 3)
    if 1 < k < ny - 2 and a <= b:
        return a, b
    return hi + 1, hi


@njit(cache=True)
def _shares_run(rm1, r0, rp1, kr, om, eps, mrow, s0, s1):
    """:func:`_node_shares` of the nodes of a stretch of a row away from the table's edges
    (``kr``, ``om``, ``mrow``, ``s0``, ``s1``: its views of ``kinds``, ``opn``, the mask and the
    two shares; ``rm1``, ``r0``, ``rp1``: of the rows of ``u`` below, at and above it, two
    columns wider on either side), the same to the last bit, in two passes.

    The first has no branch, so that the compiler works on several nodes at once: the bits of
    the carriers within ``eps`` of the steepest (none where the node is not active or its
    steepest drop is at most ``eps``), their largest drop and their count, in ``mrow``, ``s0``,
    ``s1``. The second, node by node, replaces the drop and the count with the shares, working
    out again only the drops of the pair that the split reads: the first of the steepest
    carriers (the lowest bit: the carriers are in the order of their bits) and the carriers on
    either side of it."""
    n = kr.shape[0]
    for j in range(n):
        m = om[j]
        c = r0[j + 2]
        @t g{d} = (c - {row}[j + {col}]) * {invh} if m & {bit} else -np.inf
        @tmax top = g
        low = eps if kr[j] == ACTIVE else np.inf  # a node that is not active sends nothing
        cut = top - eps
        bits = 0
        steep = 0.0
        @t bits |= {bit} if (g{d} > low) & (g{d} >= cut) else 0
        @t steep += 1.0 if (g{d} > low) & (g{d} >= cut) else 0.0
        mrow[j] = bits
        s0[j] = top
        s1[j] = steep
    for j in range(n):
        bits = np.int64(mrow[j])
        if bits == 0:
            s0[j] = 0.0
            s1[j] = 0.0
            continue
        steep = s1[j]
        if PAIR and steep <= 2.0:  # the steepest carrier, and the steeper one beside it
            m = om[j]
            c = r0[j + 2]
            b1 = bits & -bits
            top1 = 0.0
            gn = -np.inf
            gp = -np.inf
            bn = 0
            bp = 0
            @t if b1 == {bit}:
            @t     top1 = (c - {row}[j + {col}]) * {invh}
            @t     gn = (c - {nextrow}[j + {nextcol}]) * {nextinvh} if m & {nextbit} else -np.inf
            @t     gp = (c - {prevrow}[j + {prevcol}]) * {previnvh} if m & {prevbit} else -np.inf
            @t     bn = {nextbit}
            @t     bp = {prevbit}
            top2 = gn if gn >= gp else gp
            b2 = bn if gn >= gp else bp
            if top2 > eps and top2 > top1 * PAIR_COS and (steep == 1.0 or top2 >= s0[j] - eps):
                r1 = (top1 - top2 * PAIR_COS) * PAIR_INV_S2 / top1
                r2 = (top2 - top1 * PAIR_COS) * PAIR_INV_S2 / top2
                mrow[j] = b1 | b2
                s0[j] = r1 if b1 < b2 else r2
                s1[j] = r2 if b1 < b2 else r1
                continue
        s0[j] = 1.0 / steep
        s1[j] = 1.0 / steep


@njit(cache=True)
def _edge_shares(u, kinds, opn, eps, mask, share, k, lo, hi):
    """:func:`_node_shares` of nodes ``lo`` to ``hi`` of row ``k``, one by one."""
    for i in range(lo, hi + 1):
        mask[k, i], share[0, k, i], share[1, k, i] = _node_shares(u, kinds, opn[k, i], eps, k, i)


@njit(cache=True)
def _shares_row(u, kinds, opn, eps, mask, share, k, lo, hi):
    """Nodes ``lo`` to ``hi`` of row ``k`` of :func:`shares`: those away from the table's edges
    by :func:`_shares_run`, the others by :func:`_node_shares`."""
    a, b = _stretch(u, k, lo, hi)
    _edge_shares(u, kinds, opn, eps, mask, share, k, lo, min(a - 1, hi))
    _edge_shares(u, kinds, opn, eps, mask, share, k, b + 1, hi)
    if a <= b:
        _shares_run(u[k - 1, a - 2:b + 3], u[k, a - 2:b + 3], u[k + 1, a - 2:b + 3],
                    kinds[k, a:b + 1], opn[k, a:b + 1], eps, mask[k, a:b + 1],
                    share[0, k, a:b + 1], share[1, k, a:b + 1])


@njit(cache=True, parallel=True)
def shares(u, kinds, opn, eps, mask, share):
    """Splitting coefficients: the bits of the directions a node sends to, and the share toward
    the lower (``share[0]``) and the higher (``share[1]``) of two."""
    ny, nx = u.shape
    for k in prange(ny):
        _shares_row(u, kinds, opn, eps, mask, share, np.int64(k), np.int64(0), np.int64(nx - 1))


@njit(cache=True, inline="always")
def _steepest(u, m, k, i):
    """The largest reduced drop of active node ``(k, i)`` over its open directions ``m``."""
    c = u[k, i]
    @d g{d} = (c - u[k + {dk}, i + {di}]) * {invh} if m & {bit} else -np.inf
    @max top = g
    return top


@njit(cache=True, inline="always")
def _open_steepest(u, opn, k, i):
    """:func:`_steepest` of active node ``(k, i)``, compiled without the tests of the
    directions where all are open (most nodes)."""
    m = opn[k, i]
    if m == OPEN_ALL:
        return _steepest(u, OPEN_ALL, k, i)
    return _steepest(u, m, k, i)


@njit(cache=True, inline="always")
def _conversion(u, opn, k, i, vi, alpha, dx):
    """What a flat node or cavity converts: all of ``vi``, up to the lowest ceiling
    ``min_d (u_d + alpha*h_d*dx)``."""
    m = opn[k, i]
    ceiling = np.inf
    @d if m & {bit}:
    @d     ceiling = min(ceiling, u[k + {dk}, i + {di}] + alpha * {h} * dx)
    return min(vi, max(ceiling - u[k, i], 0.0))


@njit(cache=True, inline="always")
def _span_of(v, k, i, lo, hi):
    """The span ``(lo, hi)`` of row ``k`` where ``v != 0``, taking in node ``i``."""
    if v[k, i] != 0.0:
        return min(lo, i), i
    return lo, hi


@njit(cache=True)
def _deposit_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, span, known, k):
    """Row ``k`` of :func:`deposit`."""
    nx = u.shape[1]
    lo = nx
    hi = -1
    for i in range(nx):
        lo, hi = _span_of(v, k, i, lo, hi)
        if kinds[k, i] != ACTIVE or v[k, i] == 0.0:
            # nothing to deposit: u + du = u and v* = 0 (but for the sign of a zero)
            u_new[k, i] = u[k, i]
            vs[k, i] = 0.0
            continue
        # the estimates of the step rate left the steepest drop in vs (read before written)
        top = vs[k, i] if known else _open_steepest(u, opn, k, i)
        c = u[k, i]
        vi = v[k, i]
        if top > eps:
            slope = min(top / dx, alpha)
            du = gamma * dt * (alpha - slope) * vi
        else:
            du = _conversion(u, opn, k, i, vi, alpha, dx)
        u_new[k, i] = c + du
        vs[k, i] = max(vi - (u_new[k, i] - c), 0.0)  # no -ulp(u) left by round-off
    span[k, 0] = lo
    span[k, 1] = hi


@njit(cache=True)
def _steepest_run(rm2, rm1, r0, rp1, rp2, om, out):
    """:func:`_steepest` of every node of a stretch of a row away from the table's edges into
    ``out`` (``om``, ``out``: its views of ``opn`` and of the output; ``rm2`` to ``rp2``: of the
    rows of ``u`` two below to two above it, two columns wider on either side), the same to the
    last bit. No branch, so that the compiler works on several nodes at once; a node where all
    directions are closed gets ``-inf``."""
    for j in range(om.shape[0]):
        m = om[j]
        c = r0[j + 2]
        @d g{d} = (c - {row}[j + {col}]) * {invh} if m & {bit} else -np.inf
        @max top = g
        out[j] = top


@njit(cache=True)
def _estimates_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, ua, ub, tops, span, k):
    """Row ``k`` of :func:`estimates`; the steepest drops of the nodes away from the table's
    edges by :func:`_steepest_run`, first into ``ub`` (each read before it is written)."""
    nx = u.shape[1]
    a, b = _stretch(u, k, 0, nx - 1)
    if a <= b:
        _steepest_run(u[k - 2, a - 2:b + 3], u[k - 1, a - 2:b + 3], u[k, a - 2:b + 3],
                      u[k + 1, a - 2:b + 3], u[k + 2, a - 2:b + 3], opn[k, a:b + 1],
                      ub[k, a:b + 1])
    lo = nx
    hi = -1
    changed_lo = nx
    changed_hi = -1
    for i in range(nx):
        lo, hi = _span_of(v, k, i, lo, hi)
        if kinds[k, i] != ACTIVE or v[k, i] == 0.0:
            # nothing to deposit: u + du = u (but for the sign of a zero, which no rise or
            # drop of the rate can tell)
            ua[k, i] = u[k, i]
            ub[k, i] = u[k, i]
            continue
        top = ub[k, i] if a <= i <= b else _open_steepest(u, opn, k, i)
        tops[k, i] = top
        c = u[k, i]
        vi = v[k, i]
        if top > eps:
            slope = min(top / dx, alpha)
            ua[k, i] = c + gamma * 0.0 * (alpha - slope) * vi
            ub[k, i] = c + gamma * dt * (alpha - slope) * vi
        else:
            du = _conversion(u, opn, k, i, vi, alpha, dx)
            ua[k, i] = c + du
            ub[k, i] = c + du
        if not ua[k, i] == c:  # a conversion (or a NaN): ua is not u here
            changed_lo = min(changed_lo, i)
            changed_hi = i
    span[k, 0] = lo
    span[k, 1] = hi
    span[k, 2] = changed_lo
    span[k, 3] = changed_hi


@njit(cache=True, parallel=True)
def estimates(u, v, kinds, opn, dt, dx, alpha, gamma, eps, ua, ub, tops, span):
    """The two estimates of the new standing layer for the step rate, in one pass: the
    deposit of :func:`deposit` with ``dt -> 0`` into ``ua`` and with ``dt`` into ``ub``; the
    steepest drop of each active node where ``v != 0`` into ``tops`` (``vs``: the step's
    deposit reads it there, ``known``); the first and last node of each row where ``v != 0``
    into ``span[:, 0:2]`` (``nx, -1``: none), and where ``ua`` is not ``u`` (a conversion)
    into ``span[:, 2:4]``."""
    ny = u.shape[0]
    for k in prange(ny):
        _estimates_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, ua, ub, tops, span,
                       np.int64(k))


@njit(cache=True)
def forget_shares(span, nx):
    """Mark no splitting coefficients of the standing layer as known to :func:`rate_paper`
    (``span[:, 4:6] = nx, -1``): before the first step of a state, or a rate of a state that
    the last step did not make."""
    for k in range(span.shape[0]):
        span[k, 4] = nx
        span[k, 5] = -1


@njit(cache=True, inline="always")
def _reach(span, k, rows, pad, ny, nx, col):
    """The nodes of row ``k`` within ``rows`` rows and ``pad`` columns of one where ``v != 0``
    (by the rows' spans, ``span[:, col:col + 2]``; ``col = 2``: of one where ``ua != u``):
    ``(lo, hi)``, empty if ``lo > hi``."""
    lo = nx
    hi = -1
    for kk in range(max(k - rows, 0), min(k + rows, ny - 1) + 1):
        if span[kk, col + 1] >= 0:
            lo = min(lo, span[kk, col])
            hi = max(hi, span[kk, col + 1])
    return max(lo - pad, 0), min(hi + pad, nx - 1)


@njit(cache=True, parallel=True)
def deposit(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, span, known):
    """(8.1) with the full conversion of a flat node or cavity capped at the critical angle;
    the first and last node of each row where ``v != 0`` into ``span`` (``nx, -1``: none).
    ``known``: :func:`estimates` of the same ``u, v`` left the steepest drops in ``vs``."""
    ny = u.shape[0]
    for k in prange(ny):
        _deposit_row(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, span, known,
                     np.int64(k))


@njit(cache=True)
def _paper_row(u_new, vs, f, kinds, opn, dt, eps, c, mask, share, v_new, k, lo, hi):
    """Row ``k`` of the transport (8.2) of :func:`step_paper`; what it lets go into a sink.
    Outside nodes ``lo`` to ``hi`` (those within a row and a column of one where ``v != 0``)
    ``v* = 0`` at a node and its neighbours: all it gets is the source."""
    nx = u_new.shape[1]
    out_row = 0.0
    for i in range(nx):
        if kinds[k, i] != ACTIVE:
            v_new[k, i] = 0.0
            continue
        if i < lo or i > hi:
            v_new[k, i] = 0.0 + dt * f[k, i]
            continue
        m = opn[k, i]
        uc = u_new[k, i]
        vc = vs[k, i]
        higher = False
        lower = False
        flux = 0.0
        speed = 0.0
        @t if m & {bit}:
        @t     g = (u_new[k + {dk}, i + {di}] - uc) * {invh}
        @t     if g > eps:
        @t         higher = True
        @t         kk, ii = k + {dk}, i + {di}
        @t         mk = mask[kk, ii]
        @t         r_in = 0.0
        @t         if mk & {backbit}:
        @t             r_in = share[0 if (mk & {belowback}) == 0 else 1, kk, ii]
        @t         r_in *= g * {invh}
        @t         flux += r_in * (vs[k + {dk}, i + {di}] - vc)
        @t         speed += r_in
        @t     elif g < -eps:
        @t         lower = True
        if not higher:
            res = 0.0 if lower else vc
            loss = vc - res
        else:
            res = vc + c * flux
            loss = c * speed * vc
        v_new[k, i] = res + dt * f[k, i]
        if m >> SINK_SHIFT:  # a neighbour is a sink
            r = 0.0
            mk = mask[k, i]
            @t if m & {sinkbit} and mk & {bit}:
            @t     r += share[0 if (mk & {below}) == 0 else 1, k, i]
            out_row += r * loss
    return out_row


@njit(cache=True, parallel=True)
def step_paper(u, v, f, kinds, opn, dt, dx, alpha, beta, gamma, u_new, v_new, vs, row_out,
               mask, share, span, known):
    """One step of (8.1)-(8.2), advective form; returns the outflow.

    The transport reads the shares of a node only within two rows and columns of one where
    ``v != 0`` (elsewhere they multiply ``v* = 0``): they are worked out there only, and
    ``span[:, 4:6]`` keeps where, for the step rate of the next step (:func:`rate_paper`).
    ``known``: :func:`estimates` of the same ``u, v`` left the steepest drops in ``vs``.
    """
    ny, nx = u.shape
    eps = TIE_RTOL * alpha * dx
    deposit(u, v, kinds, opn, dt, dx, alpha, gamma, eps, u_new, vs, span, known)
    for k in prange(ny):
        lo, hi = _reach(span, k, 2, 2, ny, nx, 0)
        _shares_row(u_new, kinds, opn, eps, mask, share, np.int64(k), lo, hi)
        span[k, 4] = lo
        span[k, 5] = hi
    c = dt * beta / (dx * dx)
    for k in prange(ny):
        lo, hi = _reach(span, k, 1, 1, ny, nx, 0)
        row_out[k] = _paper_row(u_new, vs, f, kinds, opn, dt, eps, c, mask, share, v_new,
                                np.int64(k), lo, hi)
    total = 0.0
    for k in range(ny):
        total += row_out[k]
    return total * dx * dx


@njit(cache=True)
def _rate_row(ua, ub, v, kinds, opn, dx, alpha, eps, mask_a, share_a, mask_b, share_b, k, lo,
              hi):
    """Nodes ``lo`` to ``hi`` of row ``k`` of :func:`rate_paper`: their largest rate.

    A node counts where matter rolls: ``v > 0`` there or at a higher neighbour. Its rate sums,
    over its higher neighbours, the larger share toward it times the rise; a neighbour that
    sends it nothing in either estimate adds zero, so only those that do (the bit toward it
    in either mask) have their rise worked out, and the sum is the same to the last bit."""
    top = 0.0
    for i in range(lo, hi + 1):
        if kinds[k, i] != ACTIVE:
            continue
        m = opn[k, i]
        if not v[k, i] > 0.0:  # does matter roll toward it from a higher neighbour?
            moving = False
            @t if m & {bit} and not moving:
            @t     ga = (ua[k + {dk}, i + {di}] - ua[k, i]) * {invh}
            @t     gb = (ub[k + {dk}, i + {di}] - ub[k, i]) * {invh}
            @t     moving = max(ga, gb) > eps and v[k + {dk}, i + {di}] > 0.0
            if not moving:
                continue
        s = 0.0
        @t if m & {bit}:
        @t     kk, ii = k + {dk}, i + {di}
        @t     ma = mask_a[kk, ii]
        @t     mb = mask_b[kk, ii]
        @t     if (ma | mb) & {backbit}:
        @t         ga = (ua[kk, ii] - ua[k, i]) * {invh}
        @t         gb = (ub[kk, ii] - ub[k, i]) * {invh}
        @t         g = max(ga, gb)
        @t         if g > eps:
        @t             ra = 0.0
        @t             rb = 0.0
        @t             if ma & {backbit}:
        @t                 ra = share_a[0 if (ma & {belowback}) == 0 else 1, kk, ii]
        @t             if mb & {backbit}:
        @t                 rb = share_b[0 if (mb & {belowback}) == 0 else 1, kk, ii]
        @t             s += max(ra, rb) * min(g, alpha * dx) * {invh}
        top = max(top, s)
    return top


@njit(cache=True, parallel=True)
def rate_paper(ua, ub, v, kinds, opn, dx, alpha, rows, mask_a, share_a, mask_b, share_b, span):
    """Largest sum_d r_d*min(rise_d, alpha*h_d*dx)/h_d**2 over the nodes where matter rolls,
    on the two estimates of the new standing layer (``span`` as :func:`estimates` left it).

    A node where matter rolls has ``v > 0`` within one row and column, and the neighbours whose
    shares it reads within two: the shares of the estimates are worked out there only, the
    rates of the nodes there only. ``mask_a, share_a`` already hold the shares of ``u`` at
    nodes ``span[k, 4]`` to ``span[k, 5]`` of row ``k`` (the last step's, of what is now ``u``:
    :func:`step_paper`; ``nx, -1``: none, :func:`forget_shares`), and ``ua`` is ``u`` but
    within ``span[:, 2:4]``; a node's shares read it and its eight neighbours, so they are
    worked out again only where it or a neighbour is not, the same to the last bit."""
    ny, nx = ua.shape
    eps = TIE_RTOL * alpha * dx
    for k in prange(ny):
        lo, hi = _reach(span, k, 2, 2, ny, nx, 0)
        _shares_row(ub, kinds, opn, eps, mask_b, share_b, np.int64(k), lo, hi)
        kept_lo, kept_hi = span[k, 4], span[k, 5]
        if kept_lo > kept_hi:
            _shares_row(ua, kinds, opn, eps, mask_a, share_a, np.int64(k), lo, hi)
            continue
        changed_lo, changed_hi = _reach(span, k, 1, 1, ny, nx, 2)
        _shares_row(ua, kinds, opn, eps, mask_a, share_a, np.int64(k), lo,
                    min(hi, kept_lo - 1))
        _shares_row(ua, kinds, opn, eps, mask_a, share_a, np.int64(k), max(lo, kept_hi + 1),
                    hi)
        _shares_row(ua, kinds, opn, eps, mask_a, share_a, np.int64(k),
                    max(lo, max(kept_lo, changed_lo)), min(hi, min(kept_hi, changed_hi)))
    for k in prange(ny):
        lo, hi = _reach(span, k, 1, 1, ny, nx, 0)
        rows[k] = _rate_row(ua, ub, v, kinds, opn, dx, alpha, eps, mask_a, share_a, mask_b,
                            share_b, np.int64(k), lo, hi)
    return rows.max() if ny else 0.0
'''
