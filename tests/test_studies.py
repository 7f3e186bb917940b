"""Studies: mesh convergence (Section 6) and mass versus beta (closing remark of Section 7)."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from conftest import make_scenario
from grainflow.cli import main
from grainflow.errors import ScenarioError
from grainflow.examples import example_path
from grainflow.grids import Grid1D
from grainflow.many import studies
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario

# A cavity at x = 0.5 with critical walls and a smooth rolling layer on both walls.
CAVITY = {
    "model": {"name": "discrete-conservative", "beta": 1.0},
    "initial": {"u": "minimum(0.3, minimum(x, 1 - x), 0.05 + abs(x - 0.5))",
                "v": "0.02*maximum(0, 1 - ((x - 0.5)/0.2)**2)**2"},
    "run": {"t_end": 0.25},
}


def _profile(grid: Grid1D, u: np.ndarray) -> xr.Dataset:
    """A one-frame dataset shaped like a result, for :func:`studies.mesh_difference`."""
    frame = u[None, :]
    return xr.Dataset({"u": (("time", "x"), frame), "v": (("time", "x"), 0 * frame)},
                      coords={"time": [0.0], "x": grid.x},
                      attrs={"length": grid.length, "n": grid.n})


def test_run_all_returns_one_result_per_scenario_in_order() -> None:
    a = make_scenario(grid={"n": 20}, run={"t_end": 0.2})
    b = make_scenario(grid={"n": 30}, model={"name": "discrete-conservative"},
                      run={"t_end": 0.2})
    out = studies.run_all([a, b])
    assert [ds.sizes["x"] for ds in out] == [21, 31]
    assert [ds.attrs["model"] for ds in out] == ["discrete", "discrete-conservative"]
    np.testing.assert_array_equal(out[1]["u"].values, simulate(b)["u"].values)


def test_mesh_difference_is_exact_for_nested_and_linear_data() -> None:
    coarse, fine = Grid1D(1.0, 4), Grid1D(1.0, 8)
    # nested meshes: the finer result is injected, so identical functions differ by 0
    f = lambda x: np.sin(3 * x) * x * (1 - x)  # noqa: E731
    assert studies.mesh_difference(_profile(coarse, f(coarse.x)), _profile(fine, f(fine.x)),
                                   "u") == (0.0, 0.0)
    # non-nested meshes: linear interpolation reproduces a linear function exactly
    other = Grid1D(1.0, 6)
    sup, l1 = studies.mesh_difference(_profile(coarse, 2 * coarse.x), _profile(other, 2 * other.x),
                                      "u")
    assert sup == pytest.approx(0.0, abs=1e-15) and l1 == pytest.approx(0.0, abs=1e-15)
    # a constant offset c: sup = c, L1 = c * length
    sup, l1 = studies.mesh_difference(_profile(coarse, coarse.x + 0.1), _profile(fine, fine.x),
                                      "u")
    assert sup == pytest.approx(0.1) and l1 == pytest.approx(0.1)


def test_convergence_differences_of_u_shrink_on_a_cavity() -> None:
    sc = make_scenario(**CAVITY)
    st = studies.convergence(sc, [20, 40, 80, 160], model="discrete-conservative")
    sup = [r.sup_u for r in st.rows]
    l1 = [r.l1_u for r in st.rows]
    assert all(b < a for a, b in itertools.pairwise(sup)), sup
    assert all(b < a for a, b in itertools.pairwise(l1)), l1
    assert st.rows[1].rate_l1_u > 0 and st.rows[2].rate_l1_u > 0
    # the rate is log2 of consecutive differences for doubling meshes, on the finer pair's row
    assert st.rows[1].rate_sup_u == pytest.approx(math.log2(sup[0] / sup[1]))
    assert st.rows[2].rate_sup_u == pytest.approx(math.log2(sup[1] / sup[2]))
    assert math.isnan(st.rows[0].rate_sup_u)  # no previous difference for the first pair
    assert all(run["ledger_error"] == pytest.approx(0.0, abs=1e-15) for run in st.runs)
    assert "160" in st.table() and "rate" in st.table()


def test_convergence_compares_at_the_requested_time() -> None:
    sc = make_scenario(**CAVITY)
    st = studies.convergence(sc, [20, 40], at=0.1)
    assert st.time == 0.1 and st.model == "discrete-conservative" and len(st.rows) == 1


@pytest.mark.parametrize(("ns", "message"), [
    ([50], "at least two meshes"),
    ([50, 50], "increasing"),
    ([100, 50], "increasing"),
])
def test_convergence_rejects_bad_meshes(ns: list[int], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        studies.convergence(make_scenario(), ns)


def test_unknown_or_missing_models_are_handled() -> None:
    with pytest.raises(ScenarioError, match="unknown model 'no-such'"):
        studies.convergence(make_scenario(), [10, 20], model="no-such")
    assert studies.available_models(["discrete", "no-such", "discrete-conservative"]) == [
        "discrete", "discrete-conservative"]
    assert set(studies.available_models()) <= set(studies.STUDY_MODELS)
    assert {"discrete", "discrete-conservative"} <= set(studies.available_models())


def test_mass_vs_beta_conservative_is_zero_and_paper_variant_is_reported() -> None:
    sc = Scenario.from_toml(example_path("example-7.1")).with_overrides({"grid.n": 50})
    st = studies.mass_vs_beta(sc, [0.5, 2.0], ["discrete", "discrete-conservative"])
    assert st.models == ["discrete", "discrete-conservative"] and st.ns == [50]
    for value in st.relative["discrete-conservative"][0]:
        assert abs(value) < 1e-13  # zero to round-off, with matter falling off the edges
    for value, rolling in zip(st.relative["discrete"][0], st.of_rolling["discrete"][0],
                              strict=True):
        assert abs(value) > 1e-5  # the advective form does not conserve mass
        mass0 = sc.grid.integrate(sum(sc.initial_state()))
        v0 = sc.grid.integrate(sc.initial_state()[1])
        assert rolling == pytest.approx(value * mass0 / v0)
    assert all(t == pytest.approx(4.0) for t in st.t_end["discrete"][0])
    assert len(st.records()) == 4
    assert "discrete-conservative" in st.table()


def test_mass_vs_beta_over_a_series_of_meshes() -> None:
    sc = Scenario.from_toml(example_path("example-7.1"))
    st = studies.mass_vs_beta(sc, [1.0], ["discrete"], ns=[25, 50])
    assert st.ns == [25, 50] and len(st.records()) == 2
    assert [r["n"] for r in st.records()] == [25, 50]
    one = studies.mass_vs_beta(sc.with_overrides({"grid.n": 50}), [1.0], ["discrete"])
    assert st.relative["discrete"][1][0] == one.relative["discrete"][0][0]
    assert st.relative["discrete"][0][0] != st.relative["discrete"][1][0]


def test_convergence_against_a_reference_and_in_the_step() -> None:
    sc = make_scenario(**CAVITY)
    st = studies.convergence(sc, [20, 40], model="discrete-conservative", reference=160)
    assert [(r.coarse, r.fine) for r in st.ref_rows] == [(20, 160), (40, 160)]
    fine = simulate(studies._variant(sc, n=160, at=0.25))
    coarse = simulate(studies._variant(sc, n=20, at=0.25))
    assert st.ref_rows[0].sup_u == studies.mesh_difference(coarse, fine, "u")[0]
    assert st.ref_rows[1].rate_sup_u == pytest.approx(
        math.log2(st.ref_rows[0].sup_u / st.ref_rows[1].sup_u))
    dt = studies.convergence(sc, [40], model="discrete-conservative", cfls=[0.8, 0.4, 0.2])
    assert dt.parameter == "cfl" and dt.mesh == 40 and dt.reference == 0.2
    assert [(r.coarse, r.fine) for r in dt.rows] == [(0.8, 0.4), (0.4, 0.2)]
    # the scheme is first order in time: halving the step halves the difference
    assert 0.7 < dt.rows[1].rate_sup_u < 1.3
    with pytest.raises(ScenarioError, match="reference mesh"):
        studies.convergence(sc, [20, 40], reference=30)
    with pytest.raises(ScenarioError, match="decreasing"):
        studies.convergence(sc, [40], cfls=[0.2, 0.4])


def test_mass_vs_beta_rejects_bad_betas() -> None:
    with pytest.raises(ScenarioError, match="beta must be"):
        studies.mass_vs_beta(make_scenario(), [-1.0], ["discrete"])
    with pytest.raises(ScenarioError, match="at least one beta"):
        studies.mass_vs_beta(make_scenario(), [], ["discrete"])


def test_cli_convergence_prints_and_saves_the_table(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, [
        "convergence", "example-7.1", "--n", "20,40,80", "--at", "0.5", "--out", str(tmp_path),
        "--model", "discrete,discrete-conservative", "-q"])
    assert result.exit_code == 0, result.output
    assert "sup|du|" in result.output and "20 -> 40" in result.output
    assert "against the reference n = 80" in result.output
    with (tmp_path / "convergence-example-7.1.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["model"], r["compared"], r["coarse"], r["fine"]) for r in rows] == [
        ("discrete", "next", "20", "40"), ("discrete", "next", "40", "80"),
        ("discrete", "reference", "20", "80"), ("discrete", "reference", "40", "80"),
        ("discrete-conservative", "next", "20", "40"),
        ("discrete-conservative", "next", "40", "80"),
        ("discrete-conservative", "reference", "20", "80"),
        ("discrete-conservative", "reference", "40", "80")]
    assert float(rows[0]["sup_u"]) >= 0 and float(rows[0]["time"]) == 0.5
    assert (tmp_path / "convergence-example-7.1.png").exists()


def test_cli_mass_vs_beta(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, [
        "study", "mass-vs-beta", "example-7.2", "--beta", "0.5,1", "--set", "grid.n=40",
        "--models", "discrete-conservative", "--out", str(tmp_path), "-q"])
    assert result.exit_code == 0, result.output
    with (tmp_path / "mass-vs-beta-example-7.2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(int(r["n"]), float(r["beta"])) for r in rows] == [(40, 0.5), (40, 1.0)]
    assert all(abs(float(r["relative_mass_change"])) < 1e-13 for r in rows)
    assert (tmp_path / "mass-vs-beta-example-7.2.png").exists()


@pytest.mark.parametrize("args", [
    ["convergence", "example-7.1", "--n", "50,abc"],
    ["convergence", "example-7.1", "--n", "50"],
    ["convergence", "example-7.1", "--n", "20,40", "--model", "no-such"],
    ["study", "mass-vs-beta", "example-7.1", "--beta", "x"],
    ["study", "mass-vs-beta", "example-7.1", "--beta", "-1"],
    ["study", "mass-vs-beta", "no-such-example"],
])
def test_cli_studies_reject_bad_input_with_one_line(args: list[str], tmp_path: Path) -> None:
    result = CliRunner().invoke(main, [*args, "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and result.output.startswith("error:")
    assert not list(tmp_path.iterdir())


def test_convergence_table_gives_no_rate_on_the_first_row() -> None:
    st = studies.convergence(make_scenario(**CAVITY), [20, 40, 80], model="discrete-conservative")
    lines = st.table().splitlines()
    block = lines.index("consecutive members:")
    first, second = lines[block + 2], lines[block + 3]
    assert first.split()[4] == "-" and second.split()[4] != "-"  # the sup|du| rate column
    assert first.split()[:3] == ["20", "->", "40"]
    assert "from the previous row to this one" in st.table()


def test_studies_refuse_a_2d_scenario_in_one_line(tmp_path: Path) -> None:
    sc = Scenario.from_toml(example_path("cone"))
    with pytest.raises(ScenarioError, match="convergence study is for 1-D scenarios"):
        studies.convergence(sc, [20, 40])
    with pytest.raises(ScenarioError, match="mass-vs-beta study is for 1-D scenarios"):
        studies.mass_vs_beta(sc, [1.0], ["discrete"])
    for args in (["convergence", "cone", "--n", "20,40"], ["study", "mass-vs-beta", "cone"]):
        result = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "o")])
        assert result.exit_code == 2, result.output
        assert result.output.count("\n") == 1 and "for 1-D scenarios" in result.output
        assert not (tmp_path / "o").exists()


def test_mass_vs_beta_on_an_empty_table_under_a_source_is_over_the_poured_matter() -> None:
    sc = Scenario.from_toml(example_path("conveyor")).with_overrides(
        {"grid.n": 40, "run.t_end": 1.0})
    assert sc.grid.integrate(sum(sc.initial_state())) == 0.0  # nothing on the table at t = 0
    st = studies.mass_vs_beta(sc, [1.0], ["discrete", "discrete-conservative"])
    for m in st.models:
        assert math.isfinite(st.relative[m][0][0]) and math.isfinite(st.of_rolling[m][0][0])
    ds = simulate(studies._variant(sc, model="discrete", beta=1.0))
    poured = float(ds["inflow"].values[-1])
    assert poured > 0
    assert st.relative["discrete"][0][0] == pytest.approx(
        float(ds["ledger_error"].values[-1]) / poured)
    assert abs(st.relative["discrete-conservative"][0][0]) < 1e-12
    assert "nan" not in st.table() and "(mass(0) + inflow)" in st.table()
