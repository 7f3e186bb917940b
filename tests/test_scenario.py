"""Scenario files: the schema, defaults, and every kind of bad input the issue lists."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import make_scenario
from grainflow.errors import ScenarioError
from grainflow.scenarios import Scenario

PILE = """
[model]
name = "discrete"
alpha = 1.0
beta = 1.0
gamma = 1.0

[grid]
length = 1.0
n = 200

[initial]
u = "0.8*minimum(x, 1 - x)"
v = "0.01*(x > 0.3)*(x < 0.7)"

[source]
f = "0"

[run]
t_end = 4.0
save_every = 0.5
"""


def test_the_issue_layout_parses(tmp_path: Path) -> None:
    path = tmp_path / "pile.toml"
    path.write_text(PILE)
    sc = Scenario.from_toml(path)
    assert sc.model == "discrete"
    assert sc.grid.n == 200 and sc.grid.dx == pytest.approx(0.005)
    assert sc.run.save_times == tuple(0.5 * k for k in range(9))
    u, v = sc.initial_state()
    assert u.shape == v.shape == (201,)
    assert u.max() == pytest.approx(0.4)
    assert sc.source().is_zero


def test_round_trip_through_toml() -> None:
    sc = make_scenario(model={"beta": 0.25}, run={"save_at": [0.0, 0.1, 1.0]})
    again = Scenario.from_text(sc.to_toml())
    assert again.data == sc.data


def test_overrides_replace_keys_and_revalidate() -> None:
    sc = make_scenario().with_overrides({"model.beta": 2.0, "grid.n": 80})
    assert sc.params.beta == 2.0 and sc.grid.n == 80
    with pytest.raises(ScenarioError, match="beta"):
        make_scenario().with_overrides({"model.beta": -1.0})


def test_save_at_and_dt_and_time_dependent_source() -> None:
    sc = make_scenario(run={"save_at": [0, 0.5, 1.0], "dt": 0.001, "max_steps": 10},
                       source={"f": "0.1*(t < 0.5)*(abs(x - 0.5) < 0.1)"})
    assert sc.run.save_times == (0.0, 0.5, 1.0)
    src = sc.source()
    assert src.time_dependent and not src.is_zero
    assert src.at(0.0).max() == pytest.approx(0.1)
    assert src.at(0.7).max() == 0.0


def test_array_initial_data(tmp_path: Path) -> None:
    x = np.linspace(0, 1, 51)
    np.save(tmp_path / "u.npy", 0.5 * np.minimum(x, 1 - x))
    sc = Scenario.from_dict(
        {"initial": {"u": "u.npy", "v": "0"}, "grid": {"n": 50}, "run": {"t_end": 1.0}},
        base_dir=tmp_path,
    )
    np.testing.assert_allclose(sc.initial_state()[0], 0.5 * np.minimum(x, 1 - x))


BAD: list[tuple[dict[str, Any], str]] = [
    ({"initial": {"u": "0.8*minimum(x, 1 - x) - 0.05*(abs(x - 0.5) < 0.1)*10"}}, "negative at x="),
    ({"initial": {"u": "1.5*minimum(x, 1 - x)"}}, "critical slope (4.4) between x="),
    ({"initial": {"v": "0.01*(x > 0.3)*(x < 0.7)*log(x - x + 1) - 0.02*(x > 0.5)*(x < 0.6)"}},
     "negative"),
    ({"initial": {"v": "0.01 + 0*x"}}, "must be 0 at the table's edge x=0"),
    ({"initial": {"u": "sqrt(x - 0.5)"}}, "failed"),
    ({"initial": {"v": "exp(1000*x)*0"}}, "failed"),
    ({"model": {"alpha": 0.0}}, "alpha must be a number > 0"),
    ({"model": {"gamma": -1.0}}, "gamma must be a number > 0"),
    ({"model": {"beta": -0.5}}, "beta must be a number >= 0"),
    ({"model": {"name": "discrete-conservativ"}}, "did you mean 'discrete-conservative'"),
    ({"model": {"alpah": 1.0}}, "unknown key 'model.alpah'; did you mean 'alpha'"),
    ({"grid": {"n": 1}}, "n must be an integer >= 2"),
    ({"grid": {"n": 20.5}}, "must be an integer"),
    ({"run": {"t_end": 0.0}}, "t_end must be > 0"),
    ({"run": {"t_end": -1.0}}, "t_end must be > 0"),
    ({"run": {"save_at": [0.0, 2.0]}}, "save_at must lie in"),
    ({"run": {"cfl": 1.5}}, "cfl must lie in"),
    ({"initial": {"u": "__import__('os').getcwd()"}}, "__import__"),
    ({"source": {"f": "-1*(x > 0.5)"}}, "f is negative"),
    ({"sourc": {"f": "0"}}, "unknown section [sourc]; did you mean 'source'"),
]


@pytest.mark.parametrize(("sections", "message"), BAD)
def test_bad_input_gives_one_clear_line(sections: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        make_scenario(**sections)
    text = str(info.value)
    assert message in text
    assert "\n" not in text
    assert isinstance(info.value, ValueError)


def test_nan_and_infinite_values_are_rejected(tmp_path: Path) -> None:
    for bad in (np.nan, np.inf):
        u = np.zeros(51)
        u[10] = bad
        np.save(tmp_path / "u.npy", u)
        with pytest.raises(ScenarioError, match=r"not finite at x=0\.2 "):
            Scenario.from_dict({"initial": {"u": "u.npy"}, "grid": {"n": 50},
                                "run": {"t_end": 1.0}}, base_dir=tmp_path)


def test_array_file_of_the_wrong_length(tmp_path: Path) -> None:
    np.save(tmp_path / "v.npy", np.zeros(40))
    with pytest.raises(ScenarioError, match=r"holds 40 values .* needs \(51,\)"):
        Scenario.from_dict({"initial": {"v": "v.npy"}, "grid": {"n": 50}, "run": {"t_end": 1.0}},
                           base_dir=tmp_path)


def test_missing_file_and_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not found"):
        Scenario.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nname = 1")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        Scenario.from_toml(bad)
    with pytest.raises(ScenarioError, match=r"missing required key 'run\.t_end'"):
        Scenario.from_dict({"grid": {"n": 10}})


@pytest.mark.parametrize(("data", "message"), [
    ({"model": {"name": "discrete", "directions": 8}},
     r"directions is for the 2-D discrete models .* not for 'discrete' on a 1-D table"),
    ({"model": {"name": "hk", "directions": 16}, "grid": {"length": [1.0, 1.0], "n": [10, 10]}},
     r"directions is for the 2-D discrete models .* not for 'hk' on a 2-D table"),
    ({"model": {"name": "discrete", "directions": 6},
      "grid": {"length": [1.0, 1.0], "n": [10, 10]}}, r"directions must be 4, 8 or 16, got 6"),
    ({"model": {"name": "discrete", "directions": 8.0},
      "grid": {"length": [1.0, 1.0], "n": [10, 10]}}, r"directions must be an integer"),
])
def test_directions_are_refused_where_they_do_not_apply(data: dict[str, Any], message: str
                                                        ) -> None:
    data = {**data, "run": {"t_end": 1.0}}
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_dict(data)


def test_another_model_drops_the_stencil_of_a_discrete_scenario() -> None:
    sc = Scenario.from_dict({"model": {"name": "discrete-conservative", "directions": 16},
                             "grid": {"length": [1.0, 1.0], "n": [10, 10]},
                             "run": {"t_end": 1.0}})
    assert sc.params.directions == 16
    assert sc.with_overrides({"model.name": "hk"}).params.directions == 4
    assert sc.with_overrides({"model.name": "discrete"}).params.directions == 16


def test_typed_sections_hold_every_schema_key() -> None:
    import dataclasses

    from grainflow.scenarios import SCHEMA

    sc = make_scenario(run={"save_at": [0.0, 0.5, 1.0]}, grid={"n": [8, 6], "length": [1.0, 0.75]},
                        initial={"u": "0", "v": "0"})
    for section, keys in SCHEMA.items():
        typed = getattr(sc.sections, section)
        # a key that is a Python keyword ("from") is a field with a trailing underscore
        assert [f.name.removesuffix("_") for f in dataclasses.fields(typed)] == list(keys)
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(typed, next(iter(keys)), None)
    assert sc.sections.grid.n == (8, 6) and sc.sections.run.save_at == (0.0, 0.5, 1.0)
    assert sc.sections.model.name == sc.model == "discrete"


def test_initial_layers_and_source_are_made_once() -> None:
    sc = make_scenario(source={"f": "0.5*x"})
    u1, v1 = sc.initial_state()
    u1 += 1.0  # a run advances its layers in place: the scenario's stay as they were
    u2, v2 = sc.initial_state()
    assert u2 is not u1 and not np.array_equal(u1, u2) and np.array_equal(v1, v2)
    assert u2.max() == pytest.approx(0.4)
    assert sc.source() is sc.source()
