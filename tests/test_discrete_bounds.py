"""The state-based stable step of the discrete models (kernels/rates.py).

The step bound of both variants is ``min(1/(gamma*alpha), dx/(gamma*max v), dx**2/(beta*R))``
with ``R`` the transport rate of the current state. These tests check that it is never below the
worst-case bound of Remark 4.1, that a step at it passes the step checks on random admissible
states in the vast majority of cases, and that the kernels agree with a NumPy reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_grid, random_state, random_state_2d
from grainflow import threads
from grainflow.grids import ACTIVE, WALL, Grid1D
from grainflow.kernels import checks, rates
from grainflow.models.base import TIE_RTOL, Params
from grainflow.models.discrete import PaperDiscrete
from grainflow.models.discrete_bounds import discrete_stable_step
from grainflow.models.discrete_conservative import ConservativeDiscrete
from grainflow.reference.discrete import (
    neighbours,
    reference_deposit,
    reference_deposit_2d,
    reference_drops_2d,
    reference_shares,
    reference_shares_2d,
)

CLASSES = [PaperDiscrete, ConservativeDiscrete]
ALL = checks.ENFORCE_NONNEG | checks.ENFORCE_MONOTONE | checks.ENFORCE_SLOPE | checks.ENFORCE_MAX


def worst_rate(model, two_d: bool) -> float:
    """The rate of Remark 4.1 in units of ``alpha*dx``: the most any state can have."""
    return 1.0 if model.conservative else (4.0 if two_d else 2.0)


def state_step(model, u: np.ndarray, v: np.ndarray) -> float:
    """The state-based bound (what the paper variant steps at)."""
    return discrete_stable_step(model, u, v, worst_rate(model, u.ndim == 2))


def worst_case_step(model, v: np.ndarray) -> float:
    """The bound of Remark 4.1 before the transport rate was taken from the state."""
    p, dx = model.params, model.grid.dx
    share = 1.0 if model.conservative else (0.5 if v.ndim == 1 else 0.25)
    bounds = [1.0 / (p.gamma * p.alpha)]
    if v.max() > 0.0:
        bounds.append(dx / (p.gamma * v.max()))
    if p.beta > 0.0:
        bounds.append(share * dx / (p.beta * p.alpha))
    return min(bounds)


def other_bounds(p: Params, dx: float, v: np.ndarray) -> float:
    return min(1.0 / (p.gamma * p.alpha), dx / (p.gamma * v.max()))


# --- NumPy reference of the rates: the largest sum r*rise (paper) or r*drop (conservative),
# each neighbour taken at the larger of its rises and shares on the two estimates ua, ub ---


def reference_rate_1d(ua: np.ndarray, ub: np.ndarray, v: np.ndarray, dx: float, alpha: float,
                      conservative: bool) -> float:
    eps = TIE_RTOL * alpha * dx
    (la, ra), (lb, rb) = reference_shares(ua, eps), reference_shares(ub, eps)
    up_l = np.maximum(ua[:-2] - ua[1:-1], ub[:-2] - ub[1:-1])  # rise toward the left neighbour
    up_r = np.maximum(ua[2:] - ua[1:-1], ub[2:] - ub[1:-1])
    if conservative:
        drop = np.maximum.reduce([ua[1:-1] - ua[:-2], ua[1:-1] - ua[2:],
                                  ub[1:-1] - ub[:-2], ub[1:-1] - ub[2:]])
        moving = (v[1:-1] > 0.0) & ((up_l > eps) | (up_r > eps))
        return float(np.where(moving, np.clip(drop, 0.0, alpha * dx), 0.0).max())
    speed = (np.where(up_l > eps, np.maximum(ra, rb)[:-2] * np.minimum(up_l, alpha * dx), 0.0)
             + np.where(up_r > eps, np.maximum(la, lb)[2:] * np.minimum(up_r, alpha * dx), 0.0))
    carried = ((v[1:-1] > 0.0) | ((up_l > eps) & (v[:-2] > 0.0))
               | ((up_r > eps) & (v[2:] > 0.0)))
    return float(np.where(carried, speed, 0.0).max())


def reference_rate_2d(ua: np.ndarray, ub: np.ndarray, v: np.ndarray, kinds: np.ndarray,
                      dx: float, alpha: float, conservative: bool) -> float:
    eps = TIE_RTOL * alpha * dx
    act = kinds[1:-1, 1:-1] == ACTIVE
    da, db = reference_drops_2d(ua, kinds), reference_drops_2d(ub, kinds)  # -inf toward walls
    higher = np.any(((da < -eps) & (da > -np.inf)) | ((db < -eps) & (db > -np.inf)), axis=0)
    if conservative:
        drop = np.clip(np.maximum(da.max(axis=0), db.max(axis=0)), 0.0, alpha * dx)
        moving = act & (v[1:-1, 1:-1] > 0.0) & higher
        return float(np.where(moving, drop, 0.0).max())
    r = np.maximum(reference_shares_2d(ua, kinds, eps), reference_shares_2d(ub, kinds, eps))
    toward = (r[1][1:-1, :-2], r[0][1:-1, 2:], r[3][:-2, 1:-1], r[2][2:, 1:-1])
    speed = np.zeros_like(ua[1:-1, 1:-1])
    carried = v[1:-1, 1:-1] > 0.0
    for d, t, vn, kn in zip(range(4), toward, neighbours(v), neighbours(kinds), strict=True):
        up = np.where(kn == WALL, 0.0, np.maximum(-da[d], -db[d]))
        speed += np.where(up > eps, t * np.minimum(up, alpha * dx), 0.0)
        carried |= (up > eps) & (vn > 0.0)
    return float(np.where(act & carried, speed, 0.0).max())


def reference_bound(model, u: np.ndarray, v: np.ndarray) -> float:
    """The stable step from the reference rates on the two estimates of the new layer."""
    p, dx = model.params, model.grid.dx
    dt = other_bounds(p, dx, v)
    if u.ndim == 1:
        ua, ub = (reference_deposit(u, v, t, dx, p)[0] for t in (0.0, dt))
        rate = reference_rate_1d(ua, ub, v, dx, p.alpha, model.conservative)
    else:
        kinds = model.grid.kinds
        ua, ub = (reference_deposit_2d(u, v, kinds, t, dx, p)[0] for t in (0.0, dt))
        rate = reference_rate_2d(ua, ub, v, kinds, dx, p.alpha, model.conservative)
    worst = 1.0 if model.conservative else (2.0 if u.ndim == 1 else 4.0)
    rate = min(max(rate, p.alpha * dx), worst * p.alpha * dx)  # one critical nb .. worst case
    return min(dt, dx * dx / (p.beta * rate))


def states(rng: np.random.Generator, count: int, two_d: bool):
    """Random admissible states with random parameters: ``(grid, params, u, v)``."""
    for _ in range(count):
        p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.2, 3.0),
                   gamma=rng.uniform(0.5, 2.0))
        if two_d:
            grid = random_grid(rng)
            u, v, _ = random_state_2d(rng, grid, p.alpha)
        else:
            grid = Grid1D(1.0, 60)
            u, v = random_state(rng, grid.n, p.alpha, ties=bool(rng.random() < 0.5))
            if rng.random() < 0.5:  # gentler than critical: still admissible
                u = u * rng.uniform(0.3, 1.0)
        yield grid, p, u, v


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("two_d", [False, True])
def test_kernel_rate_matches_numpy_reference(rng, cls, two_d) -> None:
    for grid, p, u, v in states(rng, 30, two_d):
        model = cls(p, grid)
        assert state_step(model, u, v) == pytest.approx(reference_bound(model, u, v), rel=1e-12)
        # the kernels alone, on two unrelated admissible layers
        if model.conservative:  # its rate is one critical neighbour: no kernel reads the state
            continue
        ub = u * rng.uniform(0.5, 1.0)
        kinds = grid.kinds if two_d else None
        if two_d:
            got = rates.rate_paper_2d(u, ub, v, kinds, grid.dx, p.alpha, np.zeros(grid.shape[0]),
                                      bool((kinds == WALL).any()))
            want = reference_rate_2d(u, ub, v, kinds, grid.dx, p.alpha, False)
        else:
            got = rates.rate_paper_1d(u, ub, v, grid.dx, p.alpha)
            want = reference_rate_1d(u, ub, v, grid.dx, p.alpha, False)
        assert got == pytest.approx(want, rel=1e-13, abs=1e-300)


@pytest.mark.parametrize("directions", [4, 8, 16])
def test_the_two_estimates_are_the_deposits_bit_for_bit(rng, directions) -> None:
    """One pass makes the deposits of (8.1) with dt -> 0 and with dt (kernels/rates.py and
    the stencils' ``estimates``), equal to the last bit (but for the sign of a zero)."""
    from grainflow.kernels import discrete2d, stencil_codegen
    from grainflow.kernels.stencil import open_directions, stencil

    kernels = stencil_codegen.load(directions)
    for grid, p, u, v in states(rng, 20, True):
        kinds = np.ascontiguousarray(grid.kinds)
        opn = open_directions(kinds, stencil(directions))
        dt = other_bounds(p, grid.dx, v)
        eps = TIE_RTOL * p.alpha * grid.dx
        v = np.where(rng.random(v.shape) < 0.3, 0.0, v)  # nodes that roll nothing, too
        ua, ub, vs = (np.empty(grid.shape) for _ in range(3))
        # the first and last node of each row where v != 0
        where = [np.flatnonzero(row != 0.0) for row in v]
        spans = [(w[0], w[-1]) if w.size else (grid.shape[1], -1) for w in where]
        span = np.zeros((grid.shape[0], 6), np.int64)
        if directions == 4:
            rates.estimates_2d(u, v, kinds, dt, grid.dx, p.alpha, p.gamma, eps, ua, ub, True)
        else:
            kernels.estimates(u, v, kinds, opn, dt, grid.dx, p.alpha, p.gamma, eps, ua, ub,
                              vs, span)
            assert [tuple(row) for row in span[:, :2]] == spans
        for est, t in ((ua, 0.0), (ub, dt)):
            want = np.empty(grid.shape)
            span[:] = 0
            if directions == 4:
                discrete2d.deposit(u, v, kinds, t, grid.dx, p.alpha, p.gamma, eps, want, vs,
                                   span, True)
            else:
                kernels.deposit(u, v, kinds, opn, t, grid.dx, p.alpha, p.gamma, eps, want, vs,
                                span, False)
            assert np.array_equal(est, want)
            assert [tuple(row[:2]) for row in span] == spans


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("two_d", [False, True])
def test_bound_is_never_below_the_worst_case(rng, cls, two_d) -> None:
    larger = 0
    for grid, p, u, v in states(rng, 40, two_d):
        model = cls(p, grid)
        dt, old = state_step(model, u, v), worst_case_step(model, v)
        assert old <= dt <= max(old, grid.dx / (p.beta * p.alpha))  # at most one critical nb
        larger += dt > old * (1 + 1e-12)
    if model.conservative:  # its worst case is one critical neighbour: the two limits meet
        assert larger == 0
    else:
        assert larger > 0  # the state-based bound does take longer steps


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("two_d", [False, True])
def test_a_step_at_the_bound_passes_the_checks(rng, cls, two_d) -> None:
    passed = total = 0
    info = np.zeros(6)
    for grid, p, u, v in states(rng, 60, two_d):
        model = cls(p, grid)
        bound = float((u + v).max())
        dt = state_step(model, u, v)  # cfl = 1: the step itself, no margin
        u_new, v_new = np.empty_like(u), np.empty_like(v)
        out = model.step(u, v, np.zeros_like(u), dt, u_new, v_new, bound)
        tol = 1e-12 * max(bound, p.alpha * grid.length)
        if out < 0.0:  # the conservative limiter did not settle: a rejected step
            code = -1
        elif two_d:
            code = checks.check_2d(u, v, u_new, v_new, grid.dx, p.alpha, bound, tol, ALL, info,
                                   kinds=grid.kinds)
        else:
            code = checks.check_1d(u, v, u_new, v_new, grid.dx, p.alpha, bound, tol, ALL, info)
        passed += code == checks.OK
        total += 1
    assert passed == total


def test_models_take_the_state_based_bound(rng) -> None:
    """The paper variant steps at the state's rate, the conservative one at its worst case
    (one critical neighbour, where the two limits of the state's rate meet)."""
    for two_d in (False, True):
        for grid, p, u, v in states(rng, 10, two_d):
            for cls in CLASSES:
                model = cls(p, grid)
                assert model.stable_step(u, v) == state_step(model, u, v)
                if model.conservative:
                    assert model.stable_step(u, v) == worst_case_step(model, v)


@pytest.mark.parametrize("directions", [8, 16])
def test_a_step_hands_its_steepest_drops_and_shares_on_bit_for_bit(rng, directions) -> None:
    """The stencils' step reads the steepest drops the step rate's estimates left in ``vs``
    (``known``), and the next step rate reuses the step's shares of the new layer where its
    estimate with ``dt -> 0`` is that layer: the step, the shares and the rate are those worked
    out afresh, to the last bit (kernels/stencil_paper.py)."""
    converted = fresh_rows = 0
    for grid, p, u, v in states(rng, 20, True):
        model = PaperDiscrete(Params(alpha=p.alpha, beta=p.beta, gamma=p.gamma,
                                     directions=directions), grid)
        _, _, ws = model.loop_family()
        kinds, opn, vs, ua, ub, rows, ma, sa, mb, sb, span = ws
        ker = model.kernels
        eps = TIE_RTOL * p.alpha * grid.dx
        f = np.where(rng.random(grid.shape) < 0.2, rng.uniform(0, 1, grid.shape), 0.0)
        f[kinds != ACTIVE] = 0.0
        if rng.random() < 0.5:  # rolling matter in a corner only: the next span grows
            ny, nx = grid.shape
            far = np.add.outer(np.arange(ny) > ny // 3, np.arange(nx) > nx // 3) > 0
            v[far] = 0.0
            f[far] = 0.0
        dt = 0.5 * other_bounds(p, grid.dx, v) if v.max() > 0.0 else 0.01
        out: dict[bool, tuple[np.ndarray, ...]] = {}
        for known in (False, True):
            ker.estimates(u, v, kinds, opn, dt, grid.dx, p.alpha, p.gamma, eps, ua, ub, vs, span)
            un, vn = np.empty_like(u), np.empty_like(v)
            flow = ker.step_paper(u, v, f, kinds, opn, 0.5 * dt, grid.dx, p.alpha, p.beta,
                                  p.gamma, un, vn, vs, rows, ma, sa, span, known)
            out[known] = (un, vn, np.array(flow))
        assert all(np.array_equal(a, b) for a, b in zip(out[False], out[True], strict=True))
        # the next step rate, from the shares the step left, and afresh
        un, vn, _ = out[True]
        ker.estimates(un, vn, kinds, opn, dt, grid.dx, p.alpha, p.gamma, eps, ua, ub, vs, span)
        converted += int((span[:, 3] >= 0).sum())
        kept = span[:, 4:6].copy()
        reused = ker.rate_paper(ua, ub, vn, kinds, opn, grid.dx, p.alpha, rows, ma, sa, mb, sb,
                                span)
        ma_r, sa_r = ma.copy(), sa.copy()
        afresh = []
        for count in (1, 2):  # and on either number of threads
            ker.forget_shares(span, grid.shape[1])
            with threads.using(count):
                afresh.append(ker.rate_paper(ua, ub, vn, kinds, opn, grid.dx, p.alpha, rows, ma,
                                             sa, mb, sb, span))
        assert afresh == [reused] * 2
        for k in range(grid.shape[0]):  # the shares the rate reads: within two of v != 0
            near = [kk for kk in range(max(k - 2, 0), min(k + 3, grid.shape[0]))
                    if span[kk, 1] >= 0]
            if near:
                lo = max(min(span[kk, 0] for kk in near) - 2, 0)
                hi = min(max(span[kk, 1] for kk in near) + 2, grid.shape[1] - 1)
                assert np.array_equal(ma_r[k, lo:hi + 1], ma[k, lo:hi + 1])
                assert np.array_equal(sa_r[:, k, lo:hi + 1], sa[:, k, lo:hi + 1])
                fresh_rows += int(lo < kept[k, 0] or hi > kept[k, 1])
    assert converted > 0 and fresh_rows > 0  # both ways of working a share out again were met
