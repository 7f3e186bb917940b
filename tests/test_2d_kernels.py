"""The compiled 2-D kernels against their NumPy references, and the 2-D step check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_grid
from conftest import random_state_2d as random_state
from grainflow.grids import ACTIVE, SINK, WALL, Grid2D
from grainflow.kernels import checks, stencil_codegen
from grainflow.kernels.stencil import DIRECTIONS, SINK_SHIFT, open_directions, stencil
from grainflow.models.base import Params
from grainflow.models.discrete import PaperDiscrete
from grainflow.models.discrete_conservative import ConservativeDiscrete
from grainflow.reference import discrete, discrete_conservative


@pytest.mark.parametrize(
    ("cls", "reference"),
    [
        (PaperDiscrete, discrete.reference_step_2d),
        (ConservativeDiscrete, discrete_conservative.reference_step_2d),
    ],
)
def test_compiled_2d_step_matches_numpy_reference(cls, reference, rng) -> None:
    for trial in range(12):
        grid = random_grid(rng)
        p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.0, 3.0),
                   gamma=rng.uniform(0.5, 2.0))
        u, v, f = random_state(rng, grid, p.alpha)
        model = cls(p, grid)
        dt = model.stable_step(u, v) * rng.choice([0.3, 0.9, 1.0])
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        bound = np.inf
        extra: dict[str, float] = {}
        if cls.conservative and trial % 2 == 0:
            # no source: the limiter holds every total at or below the initial maximum; a
            # level a little under it makes many nodes hit it
            f[:] = 0.0
            bound = float((u + v).max()) * rng.choice([1.0, 0.8])
            extra = {"bound": bound}
        out = model.step(u, v, f, dt, u_out, v_out, bound)
        u_ref, v_ref, out_ref = reference(u, v, f, grid.kinds, dt, grid.dx, p, **extra)
        scale = max(float(v.max()), 1e-300)
        np.testing.assert_allclose(u_out, u_ref, rtol=0, atol=1e-14 * max(1.0, u.max()),
                                   err_msg=f"trial {trial}")
        np.testing.assert_allclose(v_out, v_ref, rtol=0, atol=1e-13 * scale,
                                   err_msg=f"trial {trial}")
        assert out == pytest.approx(out_ref, rel=1e-12, abs=1e-16)


@pytest.mark.parametrize("cls", [PaperDiscrete, ConservativeDiscrete])
def test_2d_step_does_not_depend_on_the_thread_count(cls, rng) -> None:
    from grainflow import threads

    grid = random_grid(rng, nx=40, ny=40)
    p = Params(alpha=1.0, beta=1.5, gamma=1.0)
    u, v, f = random_state(rng, grid, p.alpha)
    model = cls(p, grid)
    dt = model.stable_step(u, v)
    results = []
    for n in (1, 2):
        with threads.using(n):
            u_out, v_out = np.empty_like(u), np.empty_like(v)
            out = model.step(u, v, f, dt, u_out, v_out)
            results.append((u_out, v_out, out))
    (u1, v1, o1), (u2, v2, o2) = results
    assert np.array_equal(u1, u2) and np.array_equal(v1, v2) and o1 == o2


def test_compiled_frame_diagnostics_match_numpy(rng: np.random.Generator) -> None:
    """One parallel pass gives what NumPy gives: mass, max(u+v), max slope, footprint."""
    from grainflow.diagnostics import frame_diagnostics, max_slope_2d

    for _ in range(8):
        grid = random_grid(rng)
        u, v, _ = random_state(rng, grid, 1.0)
        u[grid.kinds == WALL] = 5.0  # a wall's u is no slope, but it is a height
        assert grid.wall_mask.any()
        h = u + v
        got = frame_diagnostics(grid, u, v)
        assert got["mass"] == pytest.approx(grid.cell_measure * h[grid.active].sum(), rel=1e-13)
        assert got["volume"] == got["mass"]
        assert got["max_height"] == h.max()
        assert got["max_slope"] == max_slope_2d(grid, u)
        assert got["footprint"] == grid.cell_measure * np.count_nonzero(h[grid.active] > 0.0)


# --- stencils of 8 and 16 directions ------------------------------------------------------


def _relax_stencil(values: np.ndarray, kinds: np.ndarray, count: int) -> np.ndarray:
    """Smallest field <= values that rises at most ``h_d`` along every open direction of the
    stencil (walls excepted), 0 on sinks: an admissible relief in units of ``alpha*dx``."""
    from grainflow.reference.discrete import reference_open, shifted

    sten = stencil(count)
    opn = reference_open(kinds, count)
    g = np.where(kinds == ACTIVE, values, 0.0).astype(float)
    for _ in range(g.size):
        bound = np.full(g.shape, np.inf)
        for d in range(count):
            nb = shifted(g, int(sten.dk[d]), int(sten.di[d]), np.inf)
            bound = np.where(opn[d], np.minimum(bound, nb + sten.h[d]), bound)
        new = np.where(kinds == ACTIVE, np.minimum(g, bound), 0.0)
        if np.array_equal(new, g):
            break
        g = new
    return g


def stencil_state(rng: np.random.Generator, grid: Grid2D, alpha: float, count: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An admissible state for the stencil: many ties and critical slopes, v and f >= 0."""
    kinds = grid.kinds
    relief = _relax_stencil(rng.integers(0, 8, grid.shape).astype(float), kinds, count)
    if rng.random() < 0.5:
        relief = np.minimum(relief, _relax_stencil(rng.uniform(0, 8, grid.shape), kinds, count))
    u = alpha * grid.dx * relief * rng.choice([1.0, 0.5])
    active = kinds == ACTIVE
    v = np.where(active & (rng.random(grid.shape) < 0.7), rng.uniform(0, 0.05, grid.shape), 0.0)
    f = np.where(active & (rng.random(grid.shape) < 0.3), rng.uniform(0, 2, grid.shape), 0.0)
    return np.where(active, u, 0.0), v, f


def test_open_directions_match_numpy(rng) -> None:
    from grainflow.reference.discrete import reference_open

    for count in DIRECTIONS:
        grid = random_grid(rng)
        bits = open_directions(grid.kinds, stencil(count))
        want = reference_open(grid.kinds, count)
        got = np.stack([(bits >> d) & 1 for d in range(count)]).astype(bool)
        assert np.array_equal(got, want)
        # bit d + SINK_SHIFT: open toward a sink (where the kernels count outflow)
        sten = stencil(count)
        padded = np.pad(grid.kinds, 2, constant_values=ACTIVE)
        ny, nx = grid.kinds.shape
        for d in range(count):
            a, b = 2 + sten.dk[d], 2 + sten.di[d]
            target = padded[a: a + ny, b: b + nx]
            sink = ((bits >> (d + SINK_SHIFT)) & 1).astype(bool)
            assert np.array_equal(sink, want[d] & (target == SINK))
        assert not (bits >> (SINK_SHIFT + count)).any()
        # symmetric: a pair of nodes is joined both ways or not at all
        sten = stencil(count)
        for d in range(sten.half):
            k, i = np.nonzero(want[d])
            back = want[d + sten.half][k + sten.dk[d], i + sten.di[d]]
            assert back[grid.kinds[k + sten.dk[d], i + sten.di[d]] == ACTIVE].all()


@pytest.mark.parametrize("count", [4, 8, 16])
@pytest.mark.parametrize("cls", [PaperDiscrete, ConservativeDiscrete])
def test_stencil_steps_match_numpy_reference(cls, count, rng) -> None:
    reference = (discrete.reference_step_stencil if not cls.conservative
                 else discrete_conservative.reference_step_2d)
    for trial in range(8):
        grid = random_grid(rng)
        p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.0, 3.0),
                   gamma=rng.uniform(0.5, 2.0), directions=count)
        u, v, f = stencil_state(rng, grid, p.alpha, count)
        model = cls(p, grid)
        dt = model.stable_step(u, v) * rng.choice([0.3, 1.0])
        bound, extra = np.inf, {}
        if cls.conservative and trial % 2 == 0:
            f[:] = 0.0
            bound = float((u + v).max()) * rng.choice([1.0, 0.8])
            extra = {"bound": bound}
        u_out, v_out = np.empty_like(u), np.empty_like(v)
        out = model.step(u, v, f, dt, u_out, v_out, bound)
        u_ref, v_ref, out_ref = reference(u, v, f, grid.kinds, dt, grid.dx, p, **extra)
        np.testing.assert_allclose(u_out, u_ref, rtol=0, atol=1e-14 * max(1.0, u.max()))
        np.testing.assert_allclose(v_out, v_ref, rtol=0, atol=1e-13 * max(float(v.max()), 1e-300))
        assert out == pytest.approx(out_ref, rel=1e-12, abs=1e-16)
        if count == 4 and not cls.conservative:  # the stencil reference is Section 8's
            u4, v4, _ = discrete.reference_step_2d(u, v, f, grid.kinds, dt, grid.dx, p)
            np.testing.assert_allclose(u4, u_ref, atol=1e-15)
            np.testing.assert_allclose(v4, v_ref, atol=1e-15)


@pytest.mark.parametrize("count", [4, 8, 16])
def test_paper_step_where_nothing_rolls_is_the_full_step(count, rng) -> None:
    """The paper variant works out splitting coefficients and transport only near rolling
    matter (the rows' spans of ``v != 0``): with ``v`` confined to a patch and its scratch
    left full of other numbers, the step and the step rate are those of a fresh model, and
    the step is the NumPy reference's."""
    for _trial in range(6):
        grid = random_grid(rng, nx=40, ny=30)
        p = Params(alpha=1.0, beta=rng.uniform(0.5, 3.0), gamma=1.0, directions=count)
        u, v, f = stencil_state(rng, grid, p.alpha, count)
        k0, i0 = rng.integers(3, 20), rng.integers(3, 30)
        patch = np.zeros_like(v, dtype=bool)
        patch[k0:k0 + 6, i0:i0 + 5] = True
        v = np.where(patch, v, 0.0)
        f = np.where(rng.random(f.shape) < 0.1, f, 0.0)  # a source may pour anywhere
        used, fresh = PaperDiscrete(p, grid), PaperDiscrete(p, grid)
        for a in (*used._scratch, *([used._mask] if count == 4 else [])):
            if a.dtype.kind == "f":
                a[:] = rng.uniform(0.0, 1.0, a.shape)
            elif a.ndim == 2 and a.shape[1] != 2:  # masks; not the spans
                a[:] = rng.integers(0, 255, a.shape)
        dt = fresh.stable_step(u, v)
        assert used.stable_step(u, v) == dt
        outs = []
        for model in (used, fresh):
            u_out, v_out = np.empty_like(u), np.empty_like(v)
            outs.append((u_out, v_out, model.step(u, v, f, dt, u_out, v_out)))
        (u1, v1, o1), (u2, v2, o2) = outs
        assert np.array_equal(u1, u2) and np.array_equal(v1, v2) and o1 == o2
        reference = (discrete.reference_step_2d if count == 4
                     else discrete.reference_step_stencil)
        u_ref, v_ref, out_ref = reference(u, v, f, grid.kinds, dt, grid.dx, p)
        np.testing.assert_allclose(u1, u_ref, rtol=0, atol=1e-14 * max(1.0, u.max()))
        np.testing.assert_allclose(v1, v_ref, rtol=0, atol=1e-13 * max(float(v.max()), 1e-300))
        assert o1 == pytest.approx(out_ref, rel=1e-12, abs=1e-16)


def test_a_table_without_walls_skips_the_kinds_to_the_same_result(rng) -> None:
    """On a table without walls the 4-direction paper kernels read no kinds of neighbours:
    the step and the step rate are those of the kernels that do, to the last bit."""
    for _trial in range(6):
        nx, ny = 31, 23
        x = np.linspace(0, 1, nx + 1)[None, :]
        y = np.linspace(0, ny / nx, ny + 1)[:, None]
        table = (x - 0.5) ** 2 + (y - 0.35) ** 2 < 0.45**2
        grid = Grid2D(1.0, ny / nx, nx, ny, table=table)
        p = Params(alpha=1.0, beta=rng.uniform(0.5, 3.0), gamma=1.0)
        u, v, f = random_state(rng, grid, p.alpha)
        plain, walled = PaperDiscrete(p, grid), PaperDiscrete(p, grid)
        assert not plain._walls
        walled._walls = True  # the kernels that read every kind
        dt = plain.stable_step(u, v)
        assert walled.stable_step(u, v) == dt
        outs = []
        for model in (plain, walled):
            u_out, v_out = np.empty_like(u), np.empty_like(v)
            outs.append((u_out, v_out, model.step(u, v, f, dt, u_out, v_out)))
        (u1, v1, o1), (u2, v2, o2) = outs
        assert np.array_equal(u1, u2) and np.array_equal(v1, v2) and o1 == o2


def test_the_share_masks_near_rolling_matter_are_those_of_each_node(rng) -> None:
    """The step's share masks, worked out over stretches of rows with and without walls, have
    the bits of the directions that the splitting coefficients of each node (``shares``, node
    by node) send to, wherever the transport reads them (within two rows and columns of
    rolling matter), on tables with walls, holes and tied heights."""
    from grainflow.kernels import discrete2d
    from grainflow.kernels.constants import TIE_RTOL

    for trial in range(12):
        grid = random_grid(rng, nx=int(rng.integers(3, 40)), ny=int(rng.integers(2, 30)))
        kinds = np.ascontiguousarray(grid.kinds)
        u, v, _ = random_state(rng, grid, 1.0)
        if trial % 3 == 0:  # rolling matter on a few nodes only: short stretches
            v = np.where(rng.random(v.shape) < 0.05, v, 0.0)
        active = np.flatnonzero(kinds == ACTIVE)
        if trial % 2:  # heights off the table and on walls too: those nodes send nothing
            u = np.where(kinds == ACTIVE, u, rng.uniform(0.0, 3.0 * grid.dx, u.shape))
        if not v.any() and active.size:
            v.flat[rng.choice(active)] = 0.01
        eps = TIE_RTOL * grid.dx
        span = np.zeros((u.shape[0], 6), np.int64)
        u_new, vs = np.empty_like(u), np.empty_like(u)
        walls = bool(grid.wall_mask.any())
        discrete2d.deposit(u, v, kinds, 0.01, grid.dx, 1.0, 1.0, eps, u_new, vs, span, walls)
        node_by_node = np.zeros(u.shape, np.uint8)
        for k in range(1, u.shape[0] - 1):
            for i in range(1, u.shape[1] - 1):
                r = discrete2d.shares(u_new, kinds, k, i, eps, walls)
                node_by_node[k, i] = sum(1 << d for d in range(4) if r[d] > 0.0)
        near = np.full(u.shape, 255, np.uint8)
        discrete2d._masks_near(u_new, kinds, eps, near, span, walls)
        reached = np.zeros(u.shape, bool)
        for k in range(u.shape[0]):
            lo, hi = discrete2d.reach(span, k, 2, 2, u.shape[1])
            reached[k, lo:hi + 1] = True
        assert reached.any() or not active.size
        np.testing.assert_array_equal(near[reached], node_by_node[reached],
                                      err_msg=f"trial {trial}")
        assert (near[~reached] == 255).all()  # nothing written away from rolling matter


@pytest.mark.parametrize("count", [8, 16])
@pytest.mark.parametrize("cls", [PaperDiscrete, ConservativeDiscrete])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_stencil_step_keeps_section_5_and_the_ledger(cls, count, seed) -> None:
    """Properties 5.1-5.4 along every direction of the stencil, at the stable step."""
    rng = np.random.default_rng(seed)
    grid = random_grid(rng)
    p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.0, 3.0),
               gamma=rng.uniform(0.5, 2.0), directions=count)
    u, v, f = stencil_state(rng, grid, p.alpha, count)
    f[:] = 0.0
    model = cls(p, grid)
    dt = model.stable_step(u, v)
    bound = float((u + v).max())
    u1, v1 = np.empty_like(u), np.empty_like(v)
    outflow = model.step(u, v, f, dt, u1, v1, bound)
    info = np.zeros(6)
    code = stencil_codegen.load(count).check_stencil(
        u, v, u1, v1, grid.dx, p.alpha, bound, 1e-12, 15, info, grid.kinds,
        model.open_directions)
    assert code == checks.OK, checks.MESSAGES.get(code)
    if cls.conservative:
        change = grid.integrate(u1 + v1) - grid.integrate(u + v)
        assert change == pytest.approx(-outflow, abs=1e-15 * max(1.0, grid.integrate(v)))


# --- the split of the rolling matter on 8 and 16 directions: a plane's exact transport -------


def _plane(nx: int, angle: float, slope: float) -> tuple[Grid2D, np.ndarray]:
    """A square table and a plane falling at ``slope`` toward ``angle`` (from the x axis)."""
    grid = Grid2D(1.0, 1.0, nx, nx)
    y, x = np.meshgrid(grid.y, grid.x, indexing="ij")
    u = 1.0 - slope * (np.cos(angle) * x + np.sin(angle) * y)
    return grid, np.where(grid.kinds == ACTIVE, u, 0.0)


@pytest.mark.parametrize("count", [8, 16])
def test_conservative_split_moves_a_plane_down_its_gradient(count, rng) -> None:
    """On a plane at any angle the conservative fluxes of a node move its rolling matter at
    ``beta*|grad u|`` exactly down the gradient (``sum_d q_d*h_d*dx*e_d = dt*beta*v*grad``);
    sending it all along the steepest carrier (the four-direction rule) would drift sideways by
    up to 0.35 of that speed."""
    sten = stencil(count)
    for angle in np.concatenate([rng.uniform(0, 2 * np.pi, 12), np.radians([0, 45, 30, 22.5])]):
        slope = rng.uniform(0.1, 0.9)
        grid, u = _plane(12, angle, slope)
        p = Params(alpha=1.0, beta=rng.uniform(0.5, 2.0), gamma=1.0, directions=count)
        model = ConservativeDiscrete(p, grid)
        v = np.where(grid.kinds == ACTIVE, 0.01, 0.0)
        dt = 0.5 * model.stable_step(u, v)
        u1, v1 = np.empty_like(u), np.empty_like(v)
        model.step(u, v, np.zeros_like(u), dt, u1, v1)
        k = i = 6
        vs = v[k, i] - (u1[k, i] - u[k, i])
        moved = np.zeros(2)
        for e in sten.forward_carriers:  # what (k, i) sends along e and along its opposite
            dk, di = int(sten.dk[e]), int(sten.di[e])
            ahead, behind = model._edges[e, k, i], model._edges[e, k - dk, i - di]
            moved += (max(ahead, 0.0) - max(-behind, 0.0)) * grid.dx * np.array([di, dk])
        want = dt * p.beta * vs * slope * np.array([np.cos(angle), np.sin(angle)])
        np.testing.assert_allclose(moved, want, rtol=1e-12, atol=1e-15,
                                   err_msg=f"angle {np.degrees(angle):.1f} deg")


@pytest.mark.parametrize("count", [8, 16])
def test_paper_shares_weigh_a_plane_down_its_gradient(count, rng) -> None:
    """The paper variant's splitting coefficients on a plane: ``sum_d r_d*g_d*e_d`` is the
    gradient's descent times ``dx`` (its transport along (8.2) moves matter straight down)."""
    sten = stencil(count)
    kernels = stencil_codegen.load(count)
    for angle in rng.uniform(0, 2 * np.pi, 16):
        slope = rng.uniform(0.1, 0.9)
        grid, u = _plane(12, angle, slope)
        opn = open_directions(grid.kinds, sten)
        mask, share = np.zeros(grid.shape, np.uint32), np.zeros((2, *grid.shape))
        eps = 1e-9 * grid.dx
        kernels.shares(u, grid.kinds, opn, eps, mask, share)
        k = i = 6
        weighed = np.zeros(2)
        bits = [d for d in range(count) if int(mask[k, i]) >> d & 1]
        assert len(bits) in (1, 2) and set(bits) <= set(sten.carriers)
        for j, d in enumerate(sorted(bits)):
            dk, di, h = int(sten.dk[d]), int(sten.di[d]), float(sten.h[d])
            g = (u[k, i] - u[k + dk, i + di]) / h
            weighed += share[j if len(bits) == 2 else 0, k, i] * g * np.array([di, dk]) / h
        want = grid.dx * slope * np.array([np.cos(angle), np.sin(angle)])
        np.testing.assert_allclose(weighed, want, rtol=1e-12, atol=1e-15)


def _split_of_node(u, kinds, opn, sten, eps, k, i):
    """The splitting rule of the paper variant on 8 or 16 directions at node ``(k, i)``, as
    :mod:`grainflow.kernels.stencil_templates` states it, node by node in plain Python: the
    bits of the carriers it sends to and the shares toward the lower and the higher bit."""
    from grainflow.kernels.stencil import PAIR_COS

    if kinds[k, i] != ACTIVE:
        return 0, 0.0, 0.0
    m = int(opn[k, i])
    g = {d: ((u[k, i] - u[k + int(sten.dk[d]), i + int(sten.di[d])]) * (1.0 / float(sten.h[d]))
             if m >> d & 1 else -np.inf) for d in sten.carriers}
    top = max(g.values())
    if top <= eps:
        return 0, 0.0, 0.0
    cut = top - eps
    tied = [d for d in sten.carriers if g[d] > eps and g[d] >= cut]
    if len(tied) <= 2:
        d1 = tied[0]
        nxt, prv = sten.next[d1], sten.prev[d1]
        d2 = nxt if g[nxt] >= g[prv] else prv
        g1, g2 = g[d1], g[d2]
        if g2 > eps and g2 > g1 * PAIR_COS and (len(tied) == 1 or g2 >= cut):
            inv_s2 = 1.0 / (1.0 - PAIR_COS * PAIR_COS)
            r = {d1: (g1 - g2 * PAIR_COS) * inv_s2 / g1, d2: (g2 - g1 * PAIR_COS) * inv_s2 / g2}
            lo, hi = sorted((d1, d2))
            return (1 << d1) | (1 << d2), r[lo], r[hi]
    return sum(1 << d for d in tied), 1.0 / len(tied), 1.0 / len(tied)


@pytest.mark.parametrize("count", [8, 16])
def test_paper_shares_are_the_rule_node_by_node(count, rng) -> None:
    """The compiled splitting coefficients (two passes over a stretch of a row away from the
    edges, node by node near them) equal the rule worked out node by node, to the last bit, on
    tables with walls and sinks whose heights tie often (so that pairs, ties and peaks occur)."""
    sten = stencil(count)
    kernels = stencil_codegen.load(count)
    for _ in range(12):
        ny, nx = (int(n) for n in rng.integers(5, 16, 2))
        kinds = rng.choice(np.array([ACTIVE, SINK, WALL], np.int8), size=(ny, nx),
                           p=[0.8, 0.1, 0.1])
        opn = open_directions(kinds, sten)
        u = rng.integers(0, 5, (ny, nx)) * rng.choice([0.5, 1.0 / np.sqrt(2.0), 1.0])
        u = u + rng.choice([0.0, 1e-3]) * rng.standard_normal((ny, nx))
        eps = 1e-9
        mask, share = np.zeros((ny, nx), np.uint32), np.full((2, ny, nx), 7.0)
        kernels.shares(u, kinds, opn, eps, mask, share)
        want = [[_split_of_node(u, kinds, opn, sten, eps, k, i) for i in range(nx)]
                for k in range(ny)]
        np.testing.assert_array_equal(mask, [[w[0] for w in row] for row in want])
        np.testing.assert_array_equal(share[0], [[w[1] for w in row] for row in want])
        np.testing.assert_array_equal(share[1], [[w[2] for w in row] for row in want])
