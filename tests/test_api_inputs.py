"""What the Python API takes: a scenario, a path or an example's name; NumPy arrays as initial
layers, source, table and walls (checked as a file's values are); the angle of repose in
degrees instead of alpha."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import PILE_TOML, make_scenario
from grainflow import simulate
from grainflow.diagnostics import summary_lines
from grainflow.errors import ScenarioError
from grainflow.scenarios import Scenario


def _same(a: Any, b: Any) -> None:
    for name in ("u", "v", "mass", "time", "steps"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_simulate_takes_a_scenario_a_path_or_an_example_name(tmp_path: Path) -> None:
    path = tmp_path / "pile.toml"
    path.write_text(PILE_TOML)
    _same(simulate(path), simulate(Scenario.from_toml(path)))
    _same(simulate(str(path)), simulate(Scenario.from_toml(path)))
    from grainflow.examples import example_path

    by_name = simulate("pile")
    _same(by_name, simulate(Scenario.from_toml(example_path("pile"))))
    assert by_name.attrs["scenario_name"] == "pile"
    with pytest.raises(ScenarioError, match=r"unknown example 'pyle'.*did you mean 'pile'"):
        simulate("pyle")
    with pytest.raises(ScenarioError, match=r"missing\.toml: scenario file not found"):
        simulate(tmp_path / "missing.toml")


def test_arrays_give_the_same_run_as_the_expressions_they_hold() -> None:
    sc = make_scenario(source={"f": "0.2*(x > 0.4)*(x < 0.6)"})
    u, v = sc.initial_state()
    f = sc.source().at(0.0)
    by_arrays = sc.with_overrides({"initial.u": u, "initial.v": v, "source.f": f})
    _same(simulate(by_arrays), simulate(sc))
    assert "<array 51 float64 sha256:" in by_arrays.to_toml()
    u[:] = 7.0  # the caller's array changing later changes nothing
    _same(simulate(by_arrays), simulate(sc))


def test_2d_masks_as_arrays_give_the_same_table() -> None:
    base: dict[str, Any] = {"grid": {"length": [1.0, 1.0], "n": [10, 10],
                                     "table": "(x-0.5)**2 + (y-0.5)**2 < 0.16",
                                     "walls": "(x < 0.25)*(y > 0.6)"},
                            "source": {"f": "((x-0.5)**2 + (y-0.5)**2 < 0.01)*1.0"},
                            "run": {"t_end": 0.2, "save_every": 0.1}}
    sc = Scenario.from_dict(base)
    x, y = np.meshgrid(np.linspace(0, 1, 11), np.linspace(0, 1, 11))
    table = (x - 0.5) ** 2 + (y - 0.5) ** 2 < 0.16
    walls = ((x < 0.25) & (y > 0.6)).astype(float)
    arrays = Scenario.from_dict({**base, "grid": {"length": [1.0, 1.0], "n": [10, 10],
                                                  "table": table, "walls": walls}})
    np.testing.assert_array_equal(arrays.grid.kinds, sc.grid.kinds)
    assert (arrays.grid.kinds != Scenario.from_dict(
        {**base, "grid": {"length": [1.0, 1.0], "n": [10, 10]}}).grid.kinds).any()
    run_a, run_b = simulate(arrays), simulate(sc)
    np.testing.assert_array_equal(run_a["table"].values, run_b["table"].values)


@pytest.mark.parametrize(("where", "value", "message"), [
    ("initial.u", np.zeros(50), "[initial] u: the array has shape (50,), the grid needs (51,)"),
    ("initial.v", np.full(51, np.inf), "[initial] v: the array is not finite at index (0,)"),
    ("initial.u", np.array(["a"] * 51), "[initial] u: the array holds strings"),
    ("initial.u", np.ones(51), "u must be 0 at the table's edge"),
    ("initial.v", -np.ones(51), "v is negative"),
    ("initial.u", np.r_[0.0, 0.5, np.zeros(49)], "u breaks the critical slope (4.4)"),
    ("source.f", -np.ones(51), "[source] f: f is negative"),
    ("initial.u", "<array 51 float64 sha256:00>", "stands for an array given in Python"),
])
def test_bad_arrays_are_one_line(where: str, value: Any, message: str) -> None:
    section, _, key = where.partition(".")
    with pytest.raises(ScenarioError) as err:
        make_scenario(**{section: {key: value}})
    assert message in str(err.value) and "\n" not in str(err.value)


def test_bad_mask_arrays_are_one_line() -> None:
    grid = {"length": [1.0, 1.0], "n": [10, 10]}
    for mask, message in ((np.ones((10, 11)), "table: the array has shape (10, 11), the grid "
                                              "needs (11, 11) (ny + 1 rows, nx + 1 columns)"),
                          (np.full((11, 11), np.nan), "table: the array is not finite")):
        with pytest.raises(ScenarioError) as err:
            Scenario.from_dict({"grid": {**grid, "table": mask}, "run": {"t_end": 1.0}})
        assert message in str(err.value)


def test_repose_angle_is_the_angle_whose_tangent_is_alpha() -> None:
    sc = make_scenario().with_overrides({"model.repose_angle": 40.0})
    assert sc.params.alpha == pytest.approx(math.tan(math.radians(40.0)), rel=1e-15)
    assert sc.repose_angle == 40.0 and "repose_angle = 40.0" in sc.to_toml()
    assert "alpha" not in sc.to_toml()
    same = make_scenario(model={"alpha": math.tan(math.radians(40.0))})
    _same(simulate(sc), simulate(same))
    assert make_scenario().repose_angle == pytest.approx(45.0)
    lines = summary_lines(simulate(sc))
    assert any("alpha=0.8391, angle of repose 40 degrees" in line for line in lines)
    # either one given as an override replaces the other
    assert sc.with_overrides({"model.alpha": 1.0}).repose_angle == pytest.approx(45.0)
    assert make_scenario().with_overrides({"model.repose_angle": 42.0}).params.alpha == \
        pytest.approx(math.tan(math.radians(42.0)))


@pytest.mark.parametrize(("model", "message"), [
    ({"alpha": 1.0, "repose_angle": 45.0}, "give alpha or repose_angle, not both"),
    ({"alpha": None, "repose_angle": 90.0}, "repose_angle must lie in (0, 90) degrees, got 90"),
    ({"alpha": None, "repose_angle": 0.0}, "repose_angle must lie in (0, 90) degrees, got 0"),
    ({"alpha": None, "repose_angle": "steep"}, "[model] repose_angle must be a number"),
])
def test_bad_angles_are_one_line(model: dict[str, Any], message: str) -> None:
    data = {"model": {k: v for k, v in model.items() if v is not None},
            "run": {"t_end": 1.0}}
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(data)
    assert message in str(err.value) and "\n" not in str(err.value)
