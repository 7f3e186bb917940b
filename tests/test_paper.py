"""Section 7 of the paper: Examples 7.1 and 7.2, the paper-like figure and the animation."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from grainflow.cli import main
from grainflow.diagnostics import property_report
from grainflow.examples import example_path, list_examples
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario
from grainflow.viz.profiles import (
    PAPER_TIMES,
    animate,
    animation_formats,
    pick_times,
    plot_paper_figure,
)

MODELS = ("discrete", "discrete-conservative")


def _example(name: str) -> Scenario:
    return Scenario.from_toml(example_path(name))


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, str], object]:
    """Both examples with both discrete variants, at the examples' own mesh (n = 200)."""
    out = {}
    for name in ("example-7.1", "example-7.2"):
        sc = _example(name)
        for m in MODELS:
            out[name, m] = simulate(sc, model=m)
    return out


@pytest.mark.parametrize("name", ["example-7.1", "example-7.2"])
def test_examples_use_the_papers_parameters_and_frames(name: str) -> None:
    sc = _example(name)
    assert name in list_examples() and "Section 7" in list_examples()[name]
    assert sc.params.alpha == 1.0 and sc.params.gamma == 1.0  # Section 7: alpha = gamma = 1
    assert sc.model == "discrete"  # "we employ directly the difference equations (4.1)-(4.4)"
    saved = np.asarray(sc.run.save_times)
    for t in PAPER_TIMES:
        assert np.abs(saved - t).min() < 1e-9, f"no frame at t={t}"


def test_example_7_1_has_a_cavity_at_0_3_with_critical_walls() -> None:
    sc = _example("example-7.1")
    u, v = sc.initial_state()
    x, dx = sc.grid.x, sc.grid.dx
    i = int(np.argmin(np.abs(x - 0.3)))
    assert abs(x[i] - 0.3) < 1e-12
    assert u[i - 1] > u[i] < u[i + 1]  # Fig. 7(b): slopes rising on both sides
    walls = slice(i - 10, i + 11)
    slopes = np.abs(np.diff(u[walls])) / dx
    np.testing.assert_allclose(slopes, sc.params.alpha, rtol=1e-9)  # the critical slope
    assert v[i] > 0 and v[i - 10] > 0 and v[i + 10] > 0  # rolling matter on both walls


def test_example_7_2_left_slope_turns_critical() -> None:
    sc = _example("example-7.2")
    u, v = sc.initial_state()
    x, dx = sc.grid.x, sc.grid.dx
    slope = np.diff(u) / dx
    mid = 0.5 * (x[:-1] + x[1:])
    np.testing.assert_allclose(slope[mid < 0.3], 0.5, rtol=1e-9)  # non-critical ...
    np.testing.assert_allclose(slope[(mid > 0.3) & (mid < 0.43)], 1.0, rtol=1e-9)  # ... critical
    assert (v[(x > 0.3) & (x < 0.43)] > 0).any() and (v[x < 0.28] == 0).all()


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("name", ["example-7.1", "example-7.2"])
def test_examples_keep_properties_5_1_to_5_4(runs: dict, name: str, model: str) -> None:
    ds = runs[name, model]
    assert property_report(ds) == {"5.1": True, "5.2": True, "5.3": True, "5.4": True}
    assert float(ds["time"].values[-1]) == pytest.approx(4.0)


@pytest.mark.parametrize("model", MODELS)
def test_example_7_1_fills_the_cavity_from_its_bottom(runs: dict, model: str) -> None:
    ds = runs["example-7.1", model]
    x = ds["x"].values
    u, v = ds["u"].values, ds["v"].values
    grown = u[-1] - u[0]
    assert x[int(np.argmax(grown))] == pytest.approx(0.3)  # the bottom rose most
    assert grown.max() > v[0].max()  # by more than the rolling layer's thickness there
    if model == "discrete":
        # the rolling matter has stopped: less than a millionth of it still rolls (the last
        # of it sits at the bottom, 2.3e-6 of the initial thickness, decaying)
        assert v[-1].sum() < 1e-6 * v[0].sum()
    else:
        # at the bottom it joins the standing layer at the rate gamma*alpha (as in HK, which
        # also leaves 2 % rolling at t = 4): the last of it decays, none is stuck on the walls
        assert v[-1].sum() < 0.03 * v[0].sum()
        walls = np.abs(x - 0.3) > 0.04
        assert v[-1][walls].sum() < 1e-3 * v[-1].sum()


@pytest.mark.parametrize("model", MODELS)
def test_example_7_2_grows_both_sides_of_the_corner(runs: dict, model: str) -> None:
    ds = runs["example-7.2", model]
    x = ds["x"].values
    u = ds["u"].values
    i = int(np.argmin(np.abs(x - 0.3)))
    grown = u[-1] - u[0]
    assert int(np.argmax(grown)) == i  # growth centred on the corner
    assert grown[i - 1] > 1e-3 and grown[i + 1] > 1e-3  # on both sides (Section 3, Fig. 6)
    # while the rolling matter crosses the critical part, nothing deposits there
    k = int(np.argmin(np.abs(ds["time"].values - 0.5)))
    critical = (x > 0.34) & (x < 0.42)
    assert np.abs(u[k, critical] - u[0, critical]).max() < 1e-6 * 0.03


def test_conservative_variant_balances_the_ledger_on_both_examples(runs: dict) -> None:
    for name in ("example-7.1", "example-7.2"):
        ds = runs[name, "discrete-conservative"]
        mass0 = float(ds["mass"].values[0])
        assert np.abs(ds["ledger_error"].values).max() < 1e-13 * mass0
        paper = runs[name, "discrete"]
        assert abs(float(paper["ledger_error"].values[-1])) > 1e-6 * mass0  # reported, not hidden


def test_pick_times_nearest_unique_and_within_the_run() -> None:
    times = np.array([0.0, 0.25, 0.5, 1.0, 1.5, 2.0])
    assert pick_times(times) == [0, 2, 3, 5]  # 3.0 and 4.0 lie beyond the run
    assert pick_times(times, [0.1, 0.2, 1.4]) == [0, 1, 4]
    assert pick_times(np.array([0.0, 0.1]), [5.0, 6.0]) == [0, 1]  # fallback: spread frames


def test_paper_figure_and_animation(runs: dict, tmp_path: Path) -> None:
    from PIL import Image

    ds = runs["example-7.2", "discrete"].isel(time=slice(0, None, 4))  # a few frames suffice
    png = plot_paper_figure(ds, tmp_path / "fig.png", title="Example 7.2")
    with Image.open(png) as im:
        width, height = im.size
    assert height > 0.8 * width  # three rows of two panels (a single row would be ~0.35)
    gif = animate(ds, tmp_path / "run.gif", title="Example 7.2")
    with Image.open(gif) as im:
        assert im.n_frames == ds.sizes["time"]
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        animate(ds, tmp_path / "run.avi")
    if "mp4" not in animation_formats():
        assert shutil.which("ffmpeg") is None
        with pytest.raises(ValueError, match="ffmpeg"):
            animate(ds, tmp_path / "run.mp4")


def test_cli_example_writes_result_figure_and_animation_per_model(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        main, ["example", "example-7.2", "--model", "discrete,discrete-conservative",
               "--out", str(tmp_path), "-q"])
    assert result.exit_code == 0, result.output
    for m in MODELS:
        for suffix in (".nc", "-paper.png", ".gif"):
            assert (tmp_path / f"example-7.2-{m}{suffix}").exists(), suffix
    assert (tmp_path / "example-7.2.png").exists()
