"""The 2-D continuum models (hk, modified): kernels against NumPy, the stationary pyramid."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_grid
from conftest import random_state_2d as random_state
from grainflow import threads
from grainflow.diagnostics import property_report
from grainflow.examples import example_path
from grainflow.grids import Grid2D
from grainflow.kernels.gradient2d import DIRECTIONS
from grainflow.models import hk, modified
from grainflow.models.base import Params
from grainflow.models.continuum import GRADIENTS
from grainflow.reference import plane as plane_reference
from grainflow.run.simulation import simulate
from grainflow.run.stepping import Control, RunState, evolve
from grainflow.scenarios import Scenario
from grainflow.scenarios.tableedge import MIN_FRACTION


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    with threads.using(1):
        yield


def random_edges(rng: np.random.Generator, grid: Grid2D) -> Grid2D:
    """The same table with its edge at random fractions of the links toward sinks."""
    edges = np.where(rng.random((8, *grid.shape)) < 0.7,
                     rng.uniform(MIN_FRACTION, 1.0, (8, *grid.shape)), 1.0)
    return Grid2D(grid.lx, grid.ly, grid.nx, grid.ny, table=grid.table, walls=grid.walls,
                  edges=edges)


@pytest.mark.parametrize("gradient", ["norm", "axis"])
@pytest.mark.parametrize(
    ("cls", "reference"),
    [(hk.HadelerKuttler, plane_reference.reference_hk_tendency_2d),
     (modified.ModifiedModel, plane_reference.reference_modified_tendency_2d)],
)
def test_compiled_2d_tendency_matches_numpy_reference(cls, reference, gradient, rng) -> None:
    code = GRADIENTS[gradient]
    for trial in range(8):
        grid = random_grid(rng)
        if trial % 2:
            grid = random_edges(rng, grid)
        p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.0, 3.0),
                   gamma=rng.uniform(0.5, 2.0))
        u, v, f = random_state(rng, grid, p.alpha)
        model = cls(p, grid, gradient=gradient)
        du, dv = np.empty_like(u), np.empty_like(v)
        rate = model.tendency(u, v, f, du, dv)
        edges = grid.edge_fractions
        du_ref, dv_ref, rate_ref = reference(u, v, f, grid.kinds, edges, grid.dx, p, code)
        np.testing.assert_allclose(du, du_ref, rtol=1e-13, atol=1e-13 * max(1.0, du_ref.max()))
        np.testing.assert_allclose(dv, dv_ref, rtol=1e-12,
                                   atol=1e-12 * max(1.0, np.abs(dv_ref).max()))
        assert rate == pytest.approx(rate_ref, rel=1e-12, abs=1e-15)
        assert model.stable_step(u, v) > 0.0
        np.testing.assert_array_equal(model.kernels.reach,
                                      plane_reference.reference_reach(grid.kinds, edges))


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), name=st.sampled_from(["hk", "modified"]),
       gradient=st.sampled_from(["norm", "axis"]), cut=st.booleans(),
       beta=st.one_of(st.just(0.0), st.floats(1e-3, 3.0)), cfl=st.floats(0.1, 1.0))
def test_2d_euler_step_within_stable_step_keeps_guarantees(
    seed: int, name: str, gradient: str, cut: bool, beta: float, cfl: float
) -> None:
    """One forward Euler step of cfl*stable_step on a random admissible 2-D state (walls, holes,
    edges inside the links) keeps every declared guarantee: v, u >= 0, u non-decreasing, the
    axis slopes (8.4), and for the modified model max(u + v)."""
    rng = np.random.default_rng(seed)
    grid = random_grid(rng, nx=15, ny=12)
    if cut:
        grid = random_edges(rng, grid)
    p = Params(alpha=rng.uniform(0.5, 2.0), beta=beta, gamma=rng.uniform(0.5, 2.0))
    u, v, _ = random_state(rng, grid, p.alpha)
    f = np.zeros_like(u)
    model = (hk.HadelerKuttler if name == "hk" else modified.ModifiedModel)(p, grid, gradient)
    dt = cfl * model.stable_step(u, v)
    du, dv = np.empty_like(u), np.empty_like(v)
    model.tendency(u, v, f, du, dv)
    un, vn = u + dt * du, v + dt * dv
    tol = 1e-12
    assert vn.min() >= -tol and (un >= u - tol).all()
    open_ = grid.kinds != 2  # no slope is taken toward a wall
    for steps, pairs in ((np.diff(un, axis=0), open_[1:] & open_[:-1]),
                         (np.diff(un, axis=1), open_[:, 1:] & open_[:, :-1])):
        assert (np.abs(steps[pairs]) <= p.alpha * grid.dx * (1 + 1e-9) + tol).all()
    if name == "modified":
        assert (un + vn).max() <= (u + v).max() + tol


def _run(model, scenario: Scenario) -> RunState:
    """Run ``model`` (built by hand, e.g. with an option) on ``scenario``; the final state."""
    u, v = scenario.initial_state()
    state = RunState(t=0.0, u=u, v=v, max_bound=float((u + v).max()))
    run = scenario.run
    control = Control(save_times=run.save_times, cfl=run.cfl)
    evolve(model, state, scenario.source(), scenario.grid, control, lambda s: None)
    return state


def test_hk_stationary_pile_approaches_the_pyramid() -> None:
    sc = Scenario.from_toml(example_path("pyramid"))
    ds = simulate(sc)
    grid = sc.grid
    x, y = np.meshgrid(ds["x"].values, ds["y"].values)
    exact = sc.params.alpha * np.minimum.reduce([x, 1 - x, y, 1 - y])  # distance to the edge
    err = np.abs(ds["u"].values - exact).max(axis=(1, 2)) / grid.dx
    assert err[-1] < 1.0  # within one cell height of the pyramid everywhere ...
    # ... and on average (measured 0.0027 dx; the Rouy-Tourin norm of the axis drops, which
    # reads sqrt(2)*alpha on the diagonal ridges and stops them 0.3 dx low, gave 0.021 dx)
    assert np.mean(np.abs(ds["u"].values[-1] - exact)) < 0.005 * grid.dx
    assert (np.diff(err[2:]) < 0).all()  # and still approaching it
    # the diagonal ridges are sharp: away from the top (still rising) within 0.06 dx
    far = np.hypot(x - 0.5, y - 0.5) > 0.15
    assert np.abs(ds["u"].values[-1] - exact)[far].max() < 0.06 * grid.dx
    inflow = float(ds["inflow"].values[-1])
    assert np.abs(ds["ledger_error"].values).max() < 1e-12 * inflow  # flux form: conservative
    assert False not in property_report(ds).values()
    # the pyramid's faces are planes along the axes: the axis slope builds the same pile
    state = _run(hk.HadelerKuttler(sc.params, grid, gradient="axis"), sc)
    assert np.abs(state.u - ds["u"].values[-1]).max() < 0.01 * grid.dx


def _disk(model: str, n: int, t_end: float) -> tuple[Scenario, object]:
    """``model`` on a round table of radius 0.48 under ``f = 1``, from an empty table."""
    sc = Scenario.from_dict({
        "model": {"name": model},
        "grid": {"length": [1.0, 1.0], "n": [n, n],
                 "table": "(x - 0.5)**2 + (y - 0.5)**2 < 0.48**2"},
        "initial": {"u": "0", "v": "0"},
        "source": {"f": "1.0"},
        "run": {"t_end": t_end, "save_every": t_end / 2},
    })
    return sc, simulate(sc)


def _disk_errors(sc: Scenario, ds: object, share: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``v/v*`` on the grid axes and the ring means of ``v`` over those of ``v*`` (rings two
    cells wide, 0.1 < r < 0.4), ``v* = f*r/(share*alpha*beta)``; and ``mean|v - v*|``."""
    x, y = np.meshgrid(sc.grid.x, sc.grid.y)
    r = np.hypot(x - 0.5, y - 0.5)
    v = ds["v"].values[-1]  # type: ignore[attr-defined]
    exact = r / (share * sc.params.alpha * sc.params.beta)
    on = sc.grid.active & (r > 0.1) & (r < 0.4)
    axes = on & ((np.abs(x - 0.5) < 1e-12) | (np.abs(y - 0.5) < 1e-12))
    edges = np.arange(0.1, 0.4 + 1e-12, 2 * sc.grid.dx)
    rings = np.array([v[on & (r >= a) & (r < b)].mean() / exact[on & (r >= a) & (r < b)].mean()
                      for a, b in itertools.pairwise(edges)])
    return v[axes] / exact[axes], rings, float(np.abs(v - exact)[on].mean())


def test_hk_rolling_layer_on_the_axes_of_a_disk() -> None:
    """The stationary rolling layer of HK on a round table is f*r/(2*alpha*beta), also on the
    grid axes, where the first-order upwind slope and the table's edge at the sink nodes made
    it 1.3-1.7 times too thick with depleted bands beside them (docs/2d.md)."""
    sc, ds = _disk("hk", 40, 8.0)
    axes, rings, _ = _disk_errors(sc, ds, 2.0)
    assert np.abs(axes - 1).max() < 0.10, axes  # measured 0.975-1.069 (n = 100: 0.984-0.996)
    assert np.abs(rings - 1).max() < 0.10, rings  # measured 1.032-1.085 (n = 100: 1.011-1.038)
    assert np.abs(ds["ledger_error"].values).max() < 1e-12  # type: ignore[attr-defined]
    assert False not in property_report(ds).values()


def test_modified_on_a_disk_approaches_its_stationary_cone() -> None:
    """(8.5)-(8.6) on a round table under f = 1: v -> f*r/(alpha*beta) (twice HK's: the
    advective form keeps the thickness a ray has gathered), at about first order; the apex
    drains like a 1-D peak, so nothing grows without bound."""
    errors = []
    for n in (20, 40):
        sc, ds = _disk("modified", n, 4.0)
        _axes, _rings, mean = _disk_errors(sc, ds, 1.0)
        errors.append(mean)
        assert False not in property_report(ds).values()
        centre = ds["v"].values[:, n // 2, n // 2]  # type: ignore[attr-defined]
        assert centre.max() < sc.grid.dx  # the apex holds f*dx/(4*alpha*beta), not f*t
    assert errors[1] < errors[0] and np.log2(errors[0] / errors[1]) > 0.6  # measured 0.76
    assert errors[1] < 0.06  # measured 0.052 (n = 80: 0.029)


def test_modified_2d_keeps_max_height_without_a_source() -> None:
    sc = Scenario.from_dict({
        "model": {"name": "modified"},
        "grid": {"length": [1.0, 1.0], "n": [30, 30]},
        "initial": {"u": "0.8*maximum(0, 0.3 - abs(x - 0.5) - abs(y - 0.5))",
                    "v": "0.02*((x - 0.5)**2 + (y - 0.45)**2 < 0.04)"},
        "run": {"t_end": 1.0, "save_every": 0.1},
    })
    ds = simulate(sc)
    assert False not in property_report(ds).values()
    h = ds["max_height"].values
    assert (h <= h[0] * (1 + 1e-12)).all()
    assert float(ds["u"].values[-1].sum()) > float(ds["u"].values[0].sum())


def test_bad_gradient_option_is_one_line() -> None:
    from grainflow.errors import ScenarioError

    with pytest.raises(ScenarioError, match="gradient must be one of norm, axis, got 'euclid'"):
        hk.HadelerKuttler(Params(), Grid2D(1.0, 1.0, 4, 4), gradient="euclid")
    # the old name of the axis slope is refused, naming the new one
    with pytest.raises(ScenarioError, match="gradient = 'max' is now 'axis'") as info:
        _ = Scenario.from_dict({"model": {"name": "hk", "gradient": "max"},
                                "grid": {"length": [1.0, 1.0], "n": [8, 8]},
                                "run": {"t_end": 1.0}}).params
    assert "\n" not in str(info.value)


def test_table_edge_found_where_the_expression_turns_false() -> None:
    """The edge fractions of a round table are the circle's crossings of each link."""
    radius = 0.3
    sc = Scenario.from_dict({
        "model": {"name": "hk"},
        "grid": {"length": [1.0, 1.0], "n": [25, 25],
                 "table": f"(x - 0.5)**2 + (y - 0.5)**2 < {radius}**2"},
        "run": {"t_end": 1.0},
    })
    grid = sc.grid
    edges = grid.edge_fractions
    kinds = grid.kinds
    checked = 0
    for d, (dk, di) in enumerate(DIRECTIONS):
        for k, i in zip(*np.nonzero(kinds == 1), strict=True):
            if kinds[k + dk, i + di] != 0:
                assert edges[d, k, i] == 1.0
                continue
            # solve |p + t*(q - p) - c| = radius for t in (0, 1]
            p = np.array([grid.x[i], grid.y[k]]) - 0.5
            step = np.array([di, dk]) * grid.dx
            a, b, c = step @ step, 2 * p @ step, p @ p - radius**2
            t = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
            assert edges[d, k, i] == pytest.approx(max(t, MIN_FRACTION), abs=1e-8)
            checked += 1
    assert checked > 100
    # a square table's edge is its border: the nodes there, every fraction 1
    square = Scenario.from_toml(example_path("pyramid")).grid
    assert (square.edge_fractions == 1.0).all()


def test_table_edge_stays_at_the_sinks_without_an_expression(tmp_path) -> None:
    """A mask file says nothing between the nodes, and an expression that cannot be evaluated
    there leaves the edge at the sink nodes too (every fraction 1)."""
    base = {"model": {"name": "hk"}, "grid": {"length": [1.0, 1.0], "n": [40, 40]},
            "run": {"t_end": 1.0}}
    x, y = np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41))
    np.save(tmp_path / "disk.npy", ((x - 0.5) ** 2 + (y - 0.5) ** 2 < 0.3**2).astype(float))
    masked = Scenario.from_dict({**base, "grid": {**base["grid"], "table": "disk.npy"}},
                                base_dir=tmp_path)
    assert (masked.grid.kinds == 0).sum() > 0 and (masked.grid.edge_fractions == 1.0).all()
    # the left part of the table, with a square root that is defined on the nodes only
    halves = Scenario.from_dict({**base, "grid": {
        **base["grid"], "table": "(x < 0.41) + 0*sqrt((x - 0.4)*(x - 0.425)) > 0"}})
    assert (halves.grid.kinds[:, 17] == 0).all() and (halves.grid.kinds[5:-5, 15] == 1).all()
    assert (halves.grid.edge_fractions == 1.0).all()
