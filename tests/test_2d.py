"""The 2-D discrete models (Section 8): grid, scenarios, guarantees, the examples' physics."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import random_grid
from conftest import random_state_2d as random_state
from grainflow import threads
from grainflow.diagnostics import property_report
from grainflow.errors import ScenarioError
from grainflow.examples import example_path
from grainflow.grids import ACTIVE, SINK, WALL, Grid2D
from grainflow.kernels import checks
from grainflow.models.base import Params
from grainflow.models.discrete import PaperDiscrete
from grainflow.models.discrete_conservative import ConservativeDiscrete
from grainflow.reference.discrete import reference_shares_2d
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario
from grainflow.viz.maps import section_heights

MODELS_2D = (PaperDiscrete, ConservativeDiscrete)


@pytest.fixture(autouse=True)
def _one_thread() -> Iterator[None]:
    """Small tables run on one thread (what the command line chooses for them)."""
    with threads.using(1):
        yield


def scenario_2d(**sections: dict[str, Any]) -> Scenario:
    """A small valid 2-D scenario with the given sections replaced key by key."""
    data: dict[str, dict[str, Any]] = {
        "model": {"name": "discrete-conservative"},
        "grid": {"length": [1.0, 1.0], "n": [20, 20]},
        "initial": {"u": "0", "v": "0"},
        "run": {"t_end": 0.5, "save_every": 0.25},
    }
    for name, body in sections.items():
        data.setdefault(name, {}).update(body)
    return Scenario.from_dict(data)


def example(name: str, **overrides: Any) -> Scenario:
    return Scenario.from_toml(example_path(name)).with_overrides(overrides)


# --- grid ---------------------------------------------------------------------------------


def test_grid2d_layout() -> None:
    g = Grid2D(2.0, 1.0, 40, 20)
    assert g.shape == (21, 41) and g.dims == ("y", "x") and g.dx == pytest.approx(0.05)
    assert set(g.coords()) == {"x", "y"} and g.coords()["y"].shape == (21,)
    assert g.mesh()["x"].shape == g.shape and g.mesh()["y"][3, 0] == pytest.approx(0.15)
    assert g.describe_node((3, 5)) == "x=0.25, y=0.15 (cell 3, 5)"
    assert g.describe_node(3 * 41 + 5) == g.describe_node((3, 5))
    kinds = g.kinds
    assert (kinds[0] == SINK).all() and (kinds[:, -1] == SINK).all()
    assert (kinds[1:-1, 1:-1] == ACTIVE).all()
    a = np.zeros(g.shape)
    a[1:-1, 1:-1] = 1.0
    assert g.integrate(a) == pytest.approx(19 * 39 * 0.05**2)


def test_grid2d_needs_square_cells() -> None:
    with pytest.raises(ScenarioError, match="square"):
        Grid2D(1.0, 1.0, 40, 30)


# --- scenario -----------------------------------------------------------------------------


def test_scenario_builds_table_and_walls() -> None:
    sc = scenario_2d(grid={"table": "(x-0.5)**2 + (y-0.5)**2 < 0.4**2", "walls": "x > 0.85"})
    g = sc.grid
    assert isinstance(g, Grid2D)
    assert g.kinds[10, 10] == ACTIVE and g.kinds[1, 1] == SINK and g.kinds[10, 19] == WALL
    closed = scenario_2d(grid={"walls": "all"}).grid
    assert (closed.kinds[0] == WALL).all() and (closed.kinds[1:-1, 1:-1] == ACTIVE).all()


def test_scenario_reads_a_png_table(tmp_path) -> None:
    import matplotlib.image as mpimg

    image = np.zeros((8, 16))
    image[:, :8] = 1.0  # the left half of the picture is the table
    mpimg.imsave(tmp_path / "table.png", image, cmap="gray")
    g = scenario_2d(grid={"table": str(tmp_path / "table.png")}).grid
    assert g.kinds[10, 5] == ACTIVE and g.kinds[10, 15] == SINK


@pytest.mark.parametrize(
    ("sections", "message"),
    [
        ({"initial": {"u": "3*maximum(0, 0.2 - abs(x - 0.5) - abs(y - 0.5))"}},
         r"critical slope \(8\.4\) along x between x=0\.5, y=0\.5 \(cell 10, 10\) and x=0\.55"),
        ({"initial": {"u": "0.1"}}, r"must be 0 on the table's edge \(8\.3\).*cell 0, 0"),
        ({"grid": {"table": "x < 0.5"}, "initial": {"v": "0.01*(x > 0.7)*(y > 0.3)"}},
         "v must be 0 off the table"),
        ({"grid": {"walls": "x < 0.2"}, "initial": {"v": "0.01*(x > 0.1)*(x < 0.9)"}},
         "v must be 0 on a wall"),
        ({"grid": {"n": 20}}, r"needs both length = \[Lx, Ly\] and n = \[nx, ny\]"),
        ({"grid": {"n": [20, 30]}}, "cells must be square"),
        ({"grid": {"length": [1.0, 1.0, 1.0]}}, "a number or a list"),
        ({"grid": {"table": "z < 1"}}, "unknown name 'z'"),
        ({"grid": {"table": "x < 0"}}, "no node is on the table"),
        ({"source": {"f": "-1*(x > 0.5)"}}, r"f is negative at x=0\.55, y=0 \(cell 0, 11\)"),
    ],
)
def test_bad_2d_scenarios_say_where(sections: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        scenario_2d(**sections)


def test_table_keys_are_refused_in_1d() -> None:
    with pytest.raises(ScenarioError, match="for 2-D tables"):
        Scenario.from_dict({"grid": {"length": 1.0, "n": 20, "walls": "all"},
                            "run": {"t_end": 1.0}})


# --- one step: the guarantees of Section 5 and the splitting coefficients -----------------


@pytest.mark.parametrize("cls", MODELS_2D)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_one_step_keeps_the_guarantees(cls, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(2):
        grid = random_grid(rng)
        p = Params(alpha=rng.uniform(0.5, 2.0), beta=rng.uniform(0.0, 3.0),
                   gamma=rng.uniform(0.5, 2.0))
        u, v, f = random_state(rng, grid, p.alpha)
        f[:] = 0.0
        model = cls(p, grid)
        dt = 0.9 * model.stable_step(u, v)
        u1, v1 = np.empty_like(u), np.empty_like(v)
        bound = float((u + v).max())  # what the stepper passes when no source pours
        outflow = model.step(u, v, f, dt, u1, v1, bound)
        info = np.zeros(6)
        code = checks.check_2d(u, v, u1, v1, grid.dx, p.alpha, bound, 1e-12, 15, info,
                               kinds=grid.kinds)
        assert code == checks.OK, checks.MESSAGES.get(code)
        assert outflow >= 0.0
        # (8.4) along both axes, walls excepted: the check skips empty nodes, this does not
        walls = grid.kinds == WALL
        for axis in (0, 1):
            d = np.abs(np.diff(u1, axis=axis))
            pair = (walls[1:] | walls[:-1]) if axis == 0 else (walls[:, 1:] | walls[:, :-1])
            assert d[~pair].max() <= p.alpha * grid.dx * (1 + 1e-9)
        if cls.conservative:
            change = grid.integrate(u1 + v1) - grid.integrate(u + v)
            assert change == pytest.approx(-outflow, abs=1e-15 * max(1.0, grid.integrate(v)))


@pytest.mark.parametrize("lower", [1, 2, 3, 4])
def test_peak_shares_equally_among_steepest_directions(lower: int) -> None:
    grid = Grid2D(1.0, 1.0, 10, 10)
    p = Params(alpha=1.0, beta=1.0, gamma=1.0)
    u = np.zeros(grid.shape)
    u[3:8, 3:8] = 0.5 * grid.dx  # a plateau, and a peak at its centre
    u[5, 5] = 0.7 * grid.dx
    neighbours = [(5, 4), (5, 6), (4, 5), (6, 5)]
    for k, i in neighbours[lower:]:  # the other directions are less steep
        u[k, i] = 0.6 * grid.dx
    r = reference_shares_2d(u, grid.kinds, 1e-9 * grid.dx)
    assert r[:, 5, 5].sum() == pytest.approx(1.0)
    assert sorted(r[:, 5, 5]) == pytest.approx([0.0] * (4 - lower) + [1.0 / lower] * lower)
    # the conservative variant sends a peak's rolling layer down these shares, as fluxes at
    # the speed beta*slope: q = dt*beta*r*(drop/dx)*v*/dx toward each steepest neighbour
    v = np.zeros(grid.shape)
    v[5, 5] = 1e-4
    model = ConservativeDiscrete(p, grid)
    u1, v1 = np.empty_like(u), np.empty_like(v)
    dt = 1e-3
    model.step(u, v, np.zeros(grid.shape), dt, u1, v1)
    v_star = v[5, 5] - (u1[5, 5] - u[5, 5])
    q = dt * p.beta / lower * (0.2 * grid.dx) * v_star / grid.dx**2
    got = sorted(v1[k, i] for k, i in neighbours)
    assert got == pytest.approx([0.0] * (4 - lower) + [q] * lower, rel=1e-12)
    assert v1[5, 5] == pytest.approx(v_star - lower * q, rel=1e-12)


# --- the examples (coarse meshes, short runs) ---------------------------------------------


def test_diamond_is_a_pile_with_critical_axis_slopes_and_not_round() -> None:
    ds = simulate(example("diamond", **{"grid.n": [40, 40], "run.t_end": 2.0}))
    assert False not in property_report(ds).values()
    assert np.abs(ds["ledger_error"].values).max() <= 1e-12 * float(ds["inflow"].values[-1])
    u = ds["u"].values[-1]
    # the four-direction model keeps every symmetry of the square lattice
    np.testing.assert_allclose(u, u.T, atol=1e-12)
    np.testing.assert_allclose(u, u[::-1, ::-1], atol=1e-12)
    r, along_axes, along_diag = section_heights(u, ds["x"].values, ds["y"].values, (0.5, 0.5))
    inside = (r > 0) & (along_axes > 0.02 * u.max())
    assert inside.sum() >= 4
    # lower along the diagonals at the same distance: the slope bound acts along the axes
    assert (along_diag[inside] < along_axes[inside]).all()
    assert ds["footprint"].values[-1] > ds["footprint"].values[1] > 0.0
    np.testing.assert_allclose(ds["volume"].values, ds["mass"].values)


def test_cone_with_the_paper_variant_keeps_the_properties() -> None:
    ds = simulate(example("diamond", **{"grid.n": [30, 30], "run.t_end": 1.0,
                                        "model.name": "discrete"}))
    assert False not in property_report(ds).values()
    assert ds.attrs["conservative"] == 0


def test_crater_fills_from_the_bottom_and_keeps_its_matter() -> None:
    ds = simulate(example("crater", **{"grid.n": [40, 40], "run.t_end": 6.0}))
    u0, u1 = ds["u"].values[0], ds["u"].values[-1]
    x, y = np.meshgrid(ds["x"].values, ds["y"].values)
    r = np.hypot(x - 0.5, y - 0.5)
    inflow = float(ds["inflow"].values[-1])
    assert float(ds["outflow"].values[-1]) == 0.0  # nothing reaches the table's edge
    assert np.abs(ds["ledger_error"].values).max() <= 1e-12 * inflow
    # the rolling matter has (all but) stopped: on the flat bottom it joins u at the rate
    # gamma*alpha, so once the source stops (t = 1) what is left decays like
    # exp(-gamma*alpha*t), and no faster
    assert float(ds["v"].values[-1].max()) < 1e-2 * float(ds["v"].values.max())
    dx = float(ds.attrs["dx"])
    t = ds["time"].values
    left = ds["v"].values.sum(axis=(1, 2)) * dx * dx
    one, end = int(np.argmin(np.abs(t - 1.0))), len(t) - 1
    decay = np.exp(-(t[end] - t[one]))  # gamma = alpha = 1
    assert decay * left[one] <= left[end] <= 1.5 * decay * left[one]
    gained_in_bowl = float(((u1 - u0) * (r < 0.15)).sum()) * dx * dx
    assert gained_in_bowl == pytest.approx(inflow, rel=0.02)
    # it filled from the bottom: the centre rose most, the plateau did not move
    k = int(np.argmin(r))
    rise = (u1 - u0).ravel()
    assert rise[k] == pytest.approx(rise.max())
    assert rise[k] > 0.5 * (0.2 - u0.ravel()[k])
    assert np.array_equal(u1[r > 0.2], u0[r > 0.2])
    assert False not in property_report(ds).values()


def test_wall_holds_the_pile_and_the_open_edges_let_go() -> None:
    sc = example("wall", **{"grid.n": [40, 40], "run.t_end": 3.0})
    ds = simulate(sc)
    grid = sc.grid
    inflow = float(ds["inflow"].values[-1])
    outflow = float(ds["outflow"].values[-1])
    assert outflow > 0.05 * inflow  # lost over the open edges ...
    assert np.abs(ds["ledger_error"].values).max() <= 1e-12 * inflow  # ... and accounted for
    u = ds["u"].values[-1]
    first = int(np.flatnonzero(grid.kinds[20] == ACTIVE)[0])  # first column past the wall
    assert grid.kinds[20, first - 1] == WALL
    # against the wall the pile stands far above what an open edge allows (alpha*dx)
    assert u[:, first].max() > 5 * grid.dx
    assert (ds["u"].values[:, grid.wall_mask] == 0).all()
    assert (ds["v"].values[:, grid.wall_mask] == 0).all()
    assert False not in property_report(ds).values()
    # without the wall the same pile spills over the left edge instead
    open_ds = simulate(sc.with_overrides({"grid.walls": "none"}))
    assert float(open_ds["outflow"].values[-1]) > outflow
    assert float(open_ds["u"].values[-1][:, 1].max()) <= grid.dx * (1 + 1e-9)


# --- the 2-D check ------------------------------------------------------------------------


def test_check_2d_reports_the_first_offending_node() -> None:
    shape = (6, 7)
    u = np.zeros(shape)
    v = np.zeros(shape)
    u_new = np.zeros(shape)
    v_new = np.full(shape, 0.01)
    v_new[0, :] = -1e-15  # round-off: cleared in place
    u_new[2, 3] = 0.5  # steeper than alpha*dx = 0.1 toward every neighbour
    info = np.zeros(6)
    code = checks.check_2d(u, v, u_new, v_new, 0.1, 1.0, 10.0, 1e-12, 15, info)
    assert code == checks.SLOPE
    assert int(info[0]) == 2 * 7 + 3 and info[1] == pytest.approx(5.0)
    assert (v_new[0] == 0.0).all() and info[5] == pytest.approx(0.01)
    u_new[2, 3] = 0.05
    u_new[4, 4] = -1.0
    assert checks.check_2d(u, v, u_new, v_new, 0.1, 1.0, 10.0, 1e-12, 15, info) == (
        checks.NEGATIVE
    )
    assert int(info[0]) == 4 * 7 + 4


# --- static state, output, figures and the command line ----------------------------------


@pytest.mark.parametrize("model", ["discrete", "discrete-conservative"])
def test_flat_table_reaches_the_static_state(model: str) -> None:
    ds = simulate(scenario_2d(model={"name": model},
                              initial={"v": "0.001*((x - 0.5)**2 + (y - 0.5)**2 < 0.09)"},
                              run={"t_end": 5.0, "save_every": 1.0}))
    v0 = ds["v"].values[0]
    if model == "discrete":
        assert ds.attrs["status"] == "static" and ds.attrs["static_time"] < 1.0
        assert float(ds["v"].values[-1].max()) == 0.0
        # a flat table converts its whole rolling layer where it lies (cavity rule of (8.1))
        np.testing.assert_allclose(ds["u"].values[-1], v0, atol=1e-15)
    else:
        # the rolling layer joins the standing one where it lies, at the rate gamma*alpha
        # (the deposit of (8.1) with s = 0): v = v0*exp(-gamma*alpha*t) inside the disk; only
        # the slopes the deposit itself makes at its rim move some of it outward
        x, y = np.meshgrid(ds["x"].values, ds["y"].values)
        inside = np.hypot(x - 0.5, y - 0.5) < 0.15  # away from the rim
        for k, t in enumerate(ds["time"].values):
            total = ds["u"].values[k] + ds["v"].values[k]
            np.testing.assert_allclose(total[inside], v0[inside], rtol=0.01)
            # each step keeps (1 - gamma*alpha*dt) of v, dt <= cfl*dx/(beta*alpha)
            ratio = ds["v"].values[k][inside] / v0[inside]
            dt_max = 0.9 * float(ds.attrs["dx"])
            assert (ratio <= np.exp(-t) * 1.01).all()
            assert (ratio >= np.exp(-t / (1 - dt_max)) * 0.99).all()
        assert np.abs(ds["ledger_error"].values).max() < 1e-15


def test_2d_result_round_trips_through_netcdf(tmp_path) -> None:
    from grainflow.io import open_result, write

    ds = simulate(scenario_2d(source={"f": "(x > 0.4)*(x < 0.6)*(y > 0.4)*(y < 0.6)"}))
    assert ds["u"].dims == ("time", "y", "x") and ds["u"].shape[1:] == (21, 21)
    back = open_result(write(ds, tmp_path / "r.nc"))
    for name in ("u", "v", "footprint", "volume", "mass"):
        np.testing.assert_array_equal(back[name].values, ds[name].values)
    # nondimensional: units "1", the dimension in the scenario's scales; a 2-D mass is a volume
    assert {back[k].attrs["units"] for k in ("footprint", "volume", "mass")} == {"1"}
    assert [back[k].attrs["scale"] for k in ("footprint", "volume", "mass")] == ["L2", "L3", "L3"]
    assert 0.0 < float(back["footprint"].values[-1]) <= 1.0


def test_cli_runs_a_2d_example_with_a_figure_and_an_animation(tmp_path) -> None:
    from click.testing import CliRunner

    from grainflow.cli import main

    fig, gif, out = tmp_path / "w.png", tmp_path / "w.gif", tmp_path / "w.nc"
    result = CliRunner().invoke(main, [
        "run", "wall", "-q", "--set", "grid.n=[20, 20]", "--set", "run.t_end=0.5",
        "--plot", str(fig), "--animate", str(gif), "-o", str(out),
    ])
    assert result.exit_code == 0, result.output
    assert fig.stat().st_size > 0 and gif.read_bytes()[:3] == b"GIF"
    result = CliRunner().invoke(main, ["plot", str(out), "-o", str(tmp_path / "again.png")])
    assert result.exit_code == 0 and (tmp_path / "again.png").exists()
    bad = CliRunner().invoke(main, ["run", "wall", "--animate", str(tmp_path / "w.avi")])
    assert bad.exit_code == 2 and "gif or .mp4" in bad.output
    bad = CliRunner().invoke(main, ["run", "wall", "--set", "grid.n=[20, 30]"])
    assert bad.exit_code == 2 and "square" in bad.output and "Traceback" not in bad.output


def test_check_2d_takes_no_slope_toward_a_wall() -> None:
    shape = (5, 5)
    u = np.zeros(shape)
    u[2, 2] = 0.3  # a pile 3*alpha*dx above its neighbour at (2, 1)
    kinds = np.ones(shape, dtype=np.int8)
    info = np.zeros(6)
    args = (u, np.zeros(shape), u.copy(), np.zeros(shape), 0.1, 1.0, 1.0, 1e-12, 15, info)
    kinds[:, :] = WALL
    kinds[2, 2] = ACTIVE  # walled in on every side: nothing to compare with
    assert checks.check_2d(*args, kinds=kinds) == checks.OK
    kinds[2, 1] = ACTIVE  # now an open neighbour 0.3 lower: too steep
    assert checks.check_2d(*args, kinds=kinds) == checks.SLOPE
    assert int(info[0]) == 2 * 5 + 2


def test_cone_with_sixteen_directions_is_round() -> None:
    """The same source with the paper's four directions grows a diamond; with sixteen, a cone:
    the drop from the top agrees in every direction (32 rays) far better, and no slope along
    the axes, diagonals or knight's moves exceeds alpha (the diamond's diagonals do)."""
    from grainflow.diagnostics import anisotropy

    spread, steepest = {}, {}
    for name in ("cone", "diamond"):
        ds = simulate(example(name, **{"grid.n": [40, 40], "run.t_end": 2.0}))
        assert False not in property_report(ds).values()
        u = ds["u"].values[-1]
        r, ratio = anisotropy(u, ds["x"].values, ds["y"].values, (0.5, 0.5))
        spread[name] = float(ratio[r >= 0.1].max())
        steepest[name] = float(ds["steepest_slope"].values.max())
    assert spread["cone"] < 1.045 and spread["diamond"] > 1.2  # all to the steepest: 1.056
    assert steepest["cone"] <= 1.0 + 1e-9 < 1.1 < steepest["diamond"]
