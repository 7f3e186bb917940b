"""Results that are the solution, not the scheme: the same limit in dt and in dx, cavities that
fill flat, rolling layers without lattice wiggles, frames at exactly the requested times."""

from __future__ import annotations

import numpy as np
import pytest

from grainflow import simulate
from grainflow.examples import example_path
from grainflow.scenarios import Scenario


def _example(name: str, **overrides: object) -> Scenario:
    return Scenario.from_toml(example_path(name)).with_overrides(overrides)


def _local_extrema(a: np.ndarray, rel: float = 1e-9) -> int:
    """Number of strict local extrema of a profile (steps below ``rel*max`` ignored)."""
    d = np.diff(a)
    d = d[np.abs(d) > rel * np.abs(a).max()]
    return int((np.sign(d[1:]) != np.sign(d[:-1])).sum())


@pytest.mark.parametrize("n", [100, 200])
def test_conservative_variant_does_not_depend_on_the_step(n: int) -> None:
    # Example 7.1 (a cavity with critical walls fills from rolling matter on both walls): with
    # the step divided by four the final standing layer moves by far less than the mesh moves
    # it; the rules that fired once per step moved it by 9e-3 whatever the mesh
    runs = [simulate(_example("example-7.1", **{"model.name": "discrete-conservative",
                                                "grid.n": n, "run.cfl": cfl}))
            for cfl in (0.9, 0.225)]
    a, b = (ds["u"].values[-1] for ds in runs)
    assert np.abs(a - b).max() < 2.5e-4
    coarse = simulate(_example("example-7.1", **{"model.name": "discrete-conservative",
                                                 "grid.n": n // 2}))
    assert np.abs(coarse["u"].values[-1] - a[::2]).max() > 4 * np.abs(a - b).max()


@pytest.mark.parametrize("model", ["discrete-conservative", "hk"])
def test_a_v_cavity_fills_flat_from_the_bottom(model: str) -> None:
    # critical walls, a thin rolling layer on both: the matter runs down and fills the bottom
    # flat, to the level its volume allows (a V of slope 1 filled to depth h holds h**2)
    sc = _example("cavity-fill", **{"model.name": model, "grid.n": 100, "run.t_end": 6.0})
    ds = simulate(sc)
    x = ds["x"].values
    u0, u = ds["u"].values[0], ds["u"].values[-1]
    rolled = sc.grid.integrate(ds["v"].values[0])
    level = 0.05 + np.sqrt(rolled)
    fill = np.abs(x - 0.5) < 0.6 * np.sqrt(rolled)
    assert np.abs(u[fill] - level).max() < 0.01
    assert u[fill].max() - u[fill].min() < 2e-3  # flat: no spike, no ledge
    # nothing stays on the critical walls above the fill (one node of shoulder allowed)
    above = (u0 > level + sc.grid.dx) & (np.abs(x - 0.5) < 0.25)
    assert np.abs(u[above] - u0[above]).max() < 1e-3


@pytest.mark.parametrize("n", [100, 200, 400])
def test_rolling_layer_under_a_conveyor_has_no_lattice_wiggles(n: int) -> None:
    # the demo: a source on an empty table; HK's rolling layer has 3 extrema on (0.3, 0.7) at
    # every n (the ridge and the two ends of the source); the conservative variant's matches it
    results = {}
    for model in ("hk", "discrete-conservative"):
        ds = simulate(_example("conveyor", **{"model.name": model, "grid.n": n}))
        x, v = ds["x"].values, ds["v"].sel(time=3.0).values
        results[model] = _local_extrema(v[(x > 0.3) & (x < 0.7)])
    assert results["discrete-conservative"] <= results["hk"] <= 3


@pytest.mark.parametrize("model", ["discrete", "discrete-conservative", "hk", "modified", "bcre"])
@pytest.mark.parametrize("cfl", [0.9, 0.2])
def test_frames_are_saved_at_exactly_the_requested_times(model: str, cfl: float) -> None:
    # the conveyor: a source on an empty table, frames every 0.25 to t = 3 (the step lands on
    # each instead of stopping a round-off short of it)
    sc = _example("conveyor", **{"model.name": model, "run.cfl": cfl})
    ds = simulate(sc)
    assert ds["time"].values.tolist() == list(sc.run.save_times)
    assert float(ds.sel(time=3.0)["mass"]) > 0.0
