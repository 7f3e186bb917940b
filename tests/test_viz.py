"""The figures, as far as they can be checked without eyes: colour bars, panel counts, the
table's edge and walls drawn as lines, no empty first panel for a run that starts empty, one
height axis for every model, typeset labels and the house style."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr

from grainflow.many.workflows import map_outlines
from grainflow.scenarios import Scenario
from grainflow.viz import common, compare, maps, profiles
from grainflow.viz.labels import axis_label, heading, typeset, typeset_units
from grainflow.viz.relief import Outlines, contour_step

ATTRS = {"model": "discrete", "alpha": 1.0, "beta": 0.5, "gamma": 1.0}


def _dataset_2d(frames: int = 5, n: int = 16, empty_start: bool = True) -> xr.Dataset:
    """A cone growing on an ``n x n`` table: ``u`` grows frame by frame, from nothing."""
    x = np.linspace(0.0, 1.0, n + 1)
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx - 0.5, yy - 0.5)
    t = np.arange(frames, dtype=float)
    scale = t / t[-1] if empty_start else (t + 1) / (t[-1] + 1)
    u = np.stack([np.maximum(0.0, s * 0.4 - r) for s in scale])
    u[:, [0, -1], :] = 0.0
    u[:, :, [0, -1]] = 0.0
    v = 0.01 * (u > 0) * (1.0 + np.arange(frames))[:, None, None]
    return xr.Dataset({"u": (("time", "y", "x"), u), "v": (("time", "y", "x"), v)},
                      coords={"time": t, "y": x, "x": x}, attrs=ATTRS)


def _dataset_1d(model: str, top: float, frames: int = 6, still_after: int | None = None
                ) -> xr.Dataset:
    """A pile of height ``top`` growing on a 1-D table, unchanged after ``still_after``."""
    x = np.linspace(0.0, 1.0, 41)
    t = np.linspace(0.0, 2.0, frames)
    grow = np.minimum(np.arange(frames), still_after or frames) + 0.0  # empty at t = 0
    u = np.stack([np.maximum(0.0, top * g / grow[-1] - np.abs(x - 0.5)) for g in grow])
    v = np.stack([0.01 * top * (u_k > 0) * (k < (still_after or frames))
                  for k, u_k in enumerate(u)])
    h = (u + v).max(axis=1)
    return xr.Dataset(
        {"u": (("time", "x"), u), "v": (("time", "x"), v), "max_height": ("time", h),
         "mass": ("time", (u + v).sum(axis=1) / 40), "inflow": ("time", np.zeros(frames))},
        coords={"time": t, "x": x}, attrs={**ATTRS, "model": model})


@pytest.fixture
def capture(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The figures the plotting functions would save, kept open instead."""
    figures: list[Any] = []

    def keep(fig: Any, path: Any) -> Path:
        fig.canvas.draw()
        figures.append(fig)
        return Path(path)

    for module in (maps, profiles, compare):
        monkeypatch.setattr(module, "save_figure", keep)
    yield figures
    import matplotlib.pyplot as plt

    for fig in figures:
        plt.close(fig)


def _gids(ax: Any) -> set[str]:
    return {a.get_gid() for a in ax.get_children() if a.get_gid()}


def _titles(fig: Any) -> list[str]:
    return [ax.get_title() for ax in fig.axes]


def test_maps_have_colour_bars_panels_and_outlines_as_lines(capture: list[Any]) -> None:
    from matplotlib.collections import Collection

    ds = _dataset_2d(frames=5, empty_start=False)
    walls = np.zeros(ds["u"].shape[1:], dtype=bool)
    walls[3:6, 2] = True
    table = Outlines.rectangle(walls.shape).table
    assert table is not None
    source = np.zeros_like(walls)
    source[7:10, 7:10] = True
    outlines = Outlines(table=table, walls=walls, source=source)
    maps.plot_maps(ds, "m.png", frames=4, outlines=outlines)
    (fig,) = capture
    bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == 2  # one for u, one for v
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2 * 4  # u and v at four times
    for ax in panels:
        found = {a.get_gid(): a for a in ax.get_children() if a.get_gid()}
        assert {"table-edge", "walls", "source"} <= set(found), found
        assert all(isinstance(found[g], Collection) for g in ("table-edge", "walls", "source"))
        assert found["table-edge"].get_edgecolor()[0][:3].tolist() == [0.0, 0.0, 0.0]
    # u's colour bar marks the contour step; the sections sit beside the maps
    assert any(line.get_gid() == "section" for ax in panels for line in ax.lines)
    assert sum("sections through" in title for title in _titles(fig)) == 1


def test_maps_skip_the_empty_start_and_frames_alike(capture: list[Any]) -> None:
    ds = _dataset_2d(frames=5, empty_start=True)
    assert not ds["u"].values[0].any()
    groups = maps.map_frames(ds, frames=4)
    assert groups[0][0] > 0 and len(groups) == 4
    maps.plot_maps(ds, "m.png", frames=4)
    (fig,) = capture
    assert not any(title.startswith("$t$ = 0\n") for title in _titles(fig))
    # a run whose last frames are alike shows them once
    still = ds.copy(deep=True)
    still["u"].values[3:] = still["u"].values[2]
    still["v"].values[3:] = still["v"].values[2]
    groups = maps.map_frames(still, frames=4)
    assert [len(g) for g in groups] == [1, 3]  # frames 1, then 2-4 alike


def test_maps_draw_the_walls_of_a_scenario(capture: list[Any]) -> None:
    sc = Scenario.from_dict({
        "model": {"name": "discrete-conservative"},
        "grid": {"length": [1.0, 1.0], "n": [12, 12], "walls": "x < 0.1",
                 "table": "(x - 0.5)**2 + (y - 0.5)**2 < 0.45**2"},
        "initial": {"u": "0", "v": "0"},
        "source": {"f": "(abs(x - 0.5) < 0.1)*(abs(y - 0.5) < 0.1)*(t < 1)"},
        "run": {"t_end": 1.0, "save_every": 0.5},
    })
    ds = _dataset_2d(frames=3, n=12).assign_attrs(scenario=sc.to_toml())
    outlines = map_outlines(ds)
    assert outlines is not None and outlines.walls is not None and outlines.source is not None
    assert outlines.walls.any() and not outlines.walls[:, 3:].any()
    assert outlines.source.sum() == 9  # the 3 x 3 nodes where it pours before t = 1
    assert outlines.table is not None and not outlines.table[0, 6]  # the edge, off the disk
    assert outlines.table[6, 6] and outlines.table[0, 0]  # the centre, and a wall
    assert map_outlines(ds.assign_attrs(scenario="not toml [")) is None


def test_profiles_share_axes_across_models(capture: list[Any]) -> None:
    results = [_dataset_1d("a", 0.3), _dataset_1d("b", 0.1)]
    profiles.plot_profiles(results, "p.png")
    (fig,) = capture
    tops = [ax for ax in fig.axes if ax.get_title().startswith(("a ", "b "))]
    assert len(tops) == 2 and tops[0].get_ylim() == tops[1].get_ylim()
    assert tops[0].get_ylim()[1] >= 0.3
    mass = [ax for ax in fig.axes if "mass" in ax.get_ylabel()]
    rise = [ax for ax in fig.axes if "rise of max" in ax.get_ylabel()]
    assert len(mass) == len(rise) == 1  # one axis each for every model
    assert len(mass[0].lines) == len(rise[0].lines) == 2
    # a run that starts empty draws no profile at t = 0
    labels = tops[0].get_legend_handles_labels()[1]
    assert not any(label.endswith("$t$ = 0") for label in labels)


def test_comparison_shares_the_height_axis(capture: list[Any]) -> None:
    results = {"a": _dataset_1d("a", 0.3), "b": _dataset_1d("b", 0.05)}
    compare.plot_comparison(results, "c.png")
    (fig,) = capture
    panels = [ax for ax in fig.axes if ax.get_title().split("\n")[0] in results]
    assert len(panels) == 2 and panels[0].get_ylim() == panels[1].get_ylim()


def test_paper_figure_drops_frames_alike_and_shows_the_rolling_layer(capture: list[Any]
                                                                      ) -> None:
    ds = _dataset_1d("discrete", 0.3, frames=9, still_after=4)
    times = [float(t) for t in ds["time"].values]
    profiles.plot_paper_figure(ds, "f.png", times=times)
    (fig,) = capture
    panels = [ax for ax in fig.axes if ax.get_title().startswith("$t$")]
    assert len(panels) == 5  # four frames that change, then the five alike in one panel
    assert panels[-1].get_title().endswith("(alike)")
    strips = [ax for ax in fig.axes if ax.get_ylabel().startswith("$v$")]
    assert len(strips) == 3  # one per row, labelled on the left
    # each strip at the rolling layer's scale, a hundredth of the pile's
    v1 = float(ds["v"].values[1].max())
    assert v1 > 0 and max(ax.get_ylim()[1] for ax in strips) < 0.1 * 0.3


def test_labels_are_typeset_with_units_from_the_dataset() -> None:
    ds = _dataset_1d("a", 0.3)
    assert axis_label("u") == "standing layer $u$ [L]"
    assert axis_label("mass") == "total mass [L²]"  # the scale of a nondimensional result
    assert axis_label("max_slope") == "max one-sided slope of $u$"  # dimensionless
    assert axis_label("time") == "time $t$ [T]"
    ds["time"].attrs["units"] = "s"
    assert axis_label("time", ds) == "time $t$ [s]"
    assert axis_label("u", ds, "height u+v") == "height $u+v$ [L]"
    assert typeset_units("m^3/s") == "m$^{3}$/s"
    assert typeset("alpha = 1, beta = 0.5") == "α = 1, β = 0.5"
    assert heading(ds, "pile") == "pile: a (α = 1, β = 0.5, γ = 1)"


def test_house_style_is_shipped_and_left_behind(capture: list[Any]) -> None:
    import matplotlib.pyplot as plt

    assert common.STYLE.is_file() and common.STYLE.suffix == ".mplstyle"
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert "viz/*.mplstyle" in pyproject  # package data, so it is in the wheel
    before = dict(plt.rcParams)
    profiles.plot_profiles([_dataset_1d("a", 0.3)], "p.png")
    (fig,) = capture
    assert fig.axes[0].xaxis.label.get_fontsize() == 9  # drawn in the house style
    assert dict(plt.rcParams) == before  # and the caller's settings untouched


def test_contour_step_is_round() -> None:
    assert contour_step(0.2) == 0.025
    assert contour_step(0.276) == 0.05
    assert contour_step(0.0) == 1.0
    for top in np.geomspace(1e-6, 1e3, 97):
        step = contour_step(float(top))
        mantissa = step / 10.0 ** np.floor(np.log10(step) + 1e-9)
        assert min(abs(mantissa - m) for m in (1.0, 2.0, 2.5, 5.0)) < 1e-9
        assert 3 <= top / step <= 8 + 1e-9  # about eight lines, never fewer than three


def test_comparison_leaves_out_times_when_no_model_changed(capture: list[Any]) -> None:
    moving = {"a": _dataset_1d("a", 0.3, frames=9), "b": _dataset_1d("b", 0.2, frames=9)}
    still = {"a": _dataset_1d("a", 0.3, frames=9, still_after=2),
             "b": _dataset_1d("b", 0.2, frames=9, still_after=2)}
    for results in (moving, still):
        compare.plot_comparison(results, "c.png", frames=5)
    drawn = []
    for fig in capture:
        panel = next(ax for ax in fig.axes if ax.get_title().startswith("a\n"))
        drawn.append(sum(line.get_label().startswith("$u+v$") for line in panel.lines))
    assert drawn == [5, 2]  # frames 0 and 2; 4, 6 and 8 are alike to 2 in both models
