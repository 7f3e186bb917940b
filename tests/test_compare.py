"""Several models on one scenario: the API, the ``grainflow compare`` command and its figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from grainflow.cli import load_scenario, main
from grainflow.errors import ScenarioError
from grainflow.io import open_result
from grainflow.many.compare import compare, comparison_rows, parse_models

COARSE = {"grid.n": 40, "run.t_end": 0.2, "run.save_every": 0.05}
PNG = b"\x89PNG\r\n\x1a\n"


def test_parse_models() -> None:
    assert parse_models(" hk, modified ,discrete") == ["hk", "modified", "discrete"]
    assert parse_models(["bcre"]) == ["bcre"]
    for bad, words in ((",", "at least one"), ("hk,hx", "unknown model 'hx'"),
                       ("hk,hk", "more than once")):
        with pytest.raises(ScenarioError, match=words) as info:
            parse_models(bad)
        assert "\n" not in str(info.value)


def test_compare_api_writes_one_result_per_model_and_a_figure(tmp_path: Path) -> None:
    sc = load_scenario("geyser-cavity", COARSE)
    seen: list[str] = []
    results = compare(sc, "hk,modified,discrete", tmp_path,
                      on_result=lambda m, ds: seen.append(m))
    assert list(results) == seen == ["hk", "modified", "discrete"]
    for m, ds in results.items():
        back = open_result(tmp_path / f"geyser-cavity-{m}.nc")
        assert back.attrs["model"] == m
        np.testing.assert_array_equal(back["u"].values, ds["u"].values)
    figure = tmp_path / "geyser-cavity-compare.png"
    assert figure.read_bytes()[:8] == PNG and figure.stat().st_size > 20_000
    over = {m: float(ds["max_height"].max() - ds["max_height"][0]) for m, ds in results.items()}
    assert over["hk"] > 0.01 and over["modified"] <= 1e-12 and over["discrete"] <= 1e-12
    rows = comparison_rows(results)
    assert len(rows) == 4 and rows[1].startswith("hk")


def test_compare_api_without_out_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                 ) -> None:
    monkeypatch.chdir(tmp_path)
    results = compare(load_scenario("corner", {"grid.n": 20, "run.t_end": 0.1}), ["hk", "bcre"])
    assert set(results) == {"hk", "bcre"}
    assert list(tmp_path.iterdir()) == []


def test_cli_compare(tmp_path: Path) -> None:
    args = ["compare", "geyser-cavity", "--models", "hk,modified,discrete", "--out",
            str(tmp_path), "-q"]
    for key, value in COARSE.items():
        args += ["--set", f"{key}={value}"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["geyser-cavity-compare.png", "geyser-cavity-discrete.nc",
                     "geyser-cavity-hk.nc", "geyser-cavity-modified.nc"]
    assert "overshoot" in result.output and "5.1 VIOLATED" in result.output


@pytest.mark.parametrize("models", ["hk,nope", "", "hk,hk"])
def test_cli_compare_bad_models_one_line_and_no_output(tmp_path: Path, models: str) -> None:
    result = CliRunner().invoke(main, ["compare", "geyser-cavity", "--models", models,
                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "error:" in result.output
    assert not (tmp_path / "o").exists()


def test_cli_compare_bad_scenario(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["compare", "no-such-example", "--models", "hk",
                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "unknown example" in result.output
    assert not (tmp_path / "o").exists()


def test_cli_compare_refuses_a_model_that_cannot_run_before_writing(tmp_path: Path) -> None:
    """A 2-D table with a 1-D continuum model fails up front: no result of another model."""
    scenario = tmp_path / "table2d.toml"
    scenario.write_text(
        '[model]\nname = "discrete"\n[grid]\nlength = [1.0, 1.0]\nn = [10, 10]\n'
        '[initial]\nu = "0"\nv = "0"\n[run]\nt_end = 0.1\n'
    )
    result = CliRunner().invoke(main, ["compare", str(scenario), "--models", "discrete,hk",
                                       "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "1-D" in result.output
    assert result.output.strip().count("\n") == 0
    assert not (tmp_path / "o").exists()
