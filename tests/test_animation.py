"""Animations: every saved frame, at least 3 s by default, the rate and size asked for, colour
bars fixed over the run without banding, the time and the mass on each frame, the legend off
the pile; --fps and --size and the [run] keys fps and size, with one-line errors."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.text
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from conftest import PILE_TOML, make_scenario
from grainflow.cli import main
from grainflow.errors import ScenarioError
from grainflow.playback import MIN_SECONDS, Playback, parse_size
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario
from grainflow.viz.animation import (
    DEFAULT_SIZE_1D,
    DEFAULT_SIZE_2D,
    U_CMAP,
    animate,
    map_scene,
    profile_scene,
    time_labels,
)

CONE_2D = {
    "model": {"name": "discrete-conservative"},
    "grid": {"length": [1.0, 1.0], "n": [24, 24]},
    "source": {"f": "4*((x - 0.5)**2 + (y - 0.5)**2 < 0.01)"},
    "run": {"t_end": 0.6, "save_every": 0.05},
}


@pytest.fixture(scope="module")
def run_1d() -> Any:
    return simulate(make_scenario(run={"t_end": 1.0, "save_every": 0.125}))


@pytest.fixture(scope="module")
def run_2d() -> Any:
    return simulate(Scenario.from_dict(CONE_2D, name="cone"))


def _gif(path: Path) -> tuple[int, int, tuple[int, int]]:
    """Frames, total duration [ms] and size of a GIF, read back with Pillow."""
    with Image.open(path) as im:
        total = 0
        for k in range(im.n_frames):
            im.seek(k)
            total += int(im.info["duration"])
        return im.n_frames, total, im.size


def _frame(path: Path, k: int) -> np.ndarray:
    with Image.open(path) as im:
        im.seek(k)
        return np.asarray(im.convert("RGB")).astype(int)


@pytest.mark.parametrize("which", ["run_1d", "run_2d"])
def test_every_saved_frame_for_at_least_three_seconds(which: str, request: Any,
                                                      tmp_path: Path) -> None:
    ds = request.getfixturevalue(which)
    gif = animate(ds, tmp_path / "a.gif", title="t")
    frames, ms, size = _gif(gif)
    assert frames == ds.sizes["time"] > 5
    assert ms >= 1000 * MIN_SECONDS
    assert ms < 1000 * MIN_SECONDS + 10 * frames  # not much longer: whole hundredths
    assert size == (DEFAULT_SIZE_2D if which == "run_2d" else DEFAULT_SIZE_1D)
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


@pytest.mark.parametrize("which", ["run_1d", "run_2d"])
def test_rate_and_size_are_honoured(which: str, request: Any, tmp_path: Path) -> None:
    ds = request.getfixturevalue(which)
    gif = animate(ds, tmp_path / "a.gif", playback=Playback(fps=25, size=(333, 257)))
    frames, ms, size = _gif(gif)
    assert size == (333, 257)
    assert frames == ds.sizes["time"] and ms == 40 * frames


def test_a_long_run_plays_at_twenty_frames_a_second() -> None:
    assert Playback().rate(600) == 20.0 and Playback().frame_ms(600) == 50
    assert Playback().frame_ms(7) == 430  # 7 frames of 0.43 s: 3.01 s
    assert Playback(fps=3).frame_ms(7) == 340  # a rate given is kept (2.38 s)


def _bar_column(ds: Any, size: tuple[int, int]) -> tuple[int, int, int]:
    """Column and rows of the middle of the colour bar of u in the scene of ``size``."""
    scene = map_scene(ds, "t", size)
    scene.fig.canvas.draw()
    bars = [ax for ax in scene.fig.axes if ax.get_label() == "<colorbar>"]
    box = bars[0].get_window_extent()
    matplotlib.pyplot.close(scene.fig)
    return round((box.x0 + box.x1) / 2), round(size[1] - box.y1) + 2, round(size[1] - box.y0) - 2


def test_the_colour_bar_of_u_is_drawn_smooth_and_the_same_in_every_frame(
        run_2d: Any, tmp_path: Path) -> None:
    gif = animate(run_2d, tmp_path / "a.gif")
    col, r0, r1 = _bar_column(run_2d, DEFAULT_SIZE_2D)
    ramp = np.round(255 * matplotlib.colormaps[U_CMAP](np.linspace(0, 1, 256))[:, :3])
    first, last = _frame(gif, 0)[r0:r1, col], _frame(gif, run_2d.sizes["time"] - 1)[r0:r1, col]
    np.testing.assert_array_equal(first, last)  # one scale for the whole run
    distance = np.abs(first[:, None, :] - ramp[None]).max(axis=2)
    on_ramp = distance.min(axis=1) <= 6  # rows of the ramp (not the contour marks)
    level = distance.argmin(axis=1)[on_ramp]
    assert on_ramp.mean() > 0.9 and r1 - r0 > 300
    assert level[0] > 250 and level[-1] < 5  # the whole ramp, top to bottom
    assert (np.diff(level) <= 0).all()
    assert len(set(level.tolist())) >= 64  # smooth: no palette of a few colours
    assert np.diff(level).min() >= -6  # no band wider than 6 of the 256 levels


def test_each_frame_says_its_time_and_mass_and_the_legend_is_off_the_pile(
        run_1d: Any, run_2d: Any) -> None:
    scene = profile_scene(run_1d, "t")
    scene.fig.canvas.draw()
    ax = scene.fig.axes[0]
    legend = scene.fig.legends[0].get_window_extent()
    assert not legend.overlaps(ax.get_window_extent())
    for i in (0, 3, run_1d.sizes["time"] - 1):
        texts = [a.get_text() for a in scene.update(i) if isinstance(a, matplotlib.text.Text)]
        t, m = float(run_1d["time"].values[i]), float(run_1d["mass"].values[i])
        assert f"t = {t:.3g}" in texts and f"mass = {m:.6g}" in texts
    matplotlib.pyplot.close(scene.fig)
    scene = map_scene(run_2d, "t")
    texts = [a.get_text() for a in scene.update(4) if isinstance(a, matplotlib.text.Text)]
    t, m = float(run_2d["time"].values[4]), float(run_2d["mass"].values[4])
    assert f"t = {t:.3g}" in texts and f"mass = {m:.6g}" in texts
    matplotlib.pyplot.close(scene.fig)


def test_time_stamps_tell_close_times_apart() -> None:
    assert time_labels(np.array([0.0, 0.5, 1.0])) == ["t = 0", "t = 0.5", "t = 1"]
    close = time_labels(np.array([1.0, 1.0001, 1.0002]))
    assert len(set(close)) == 3 and close[1] == "t = 1.0001"


def _ffmpeg() -> str | None:
    found = shutil.which("ffmpeg")
    if found is None:
        try:
            import imageio_ffmpeg  # type: ignore[import-not-found]
        except ImportError:
            return None
        found = imageio_ffmpeg.get_ffmpeg_exe()
    return found


def test_mp4_through_ffmpeg(run_2d: Any, tmp_path: Path, monkeypatch: Any) -> None:
    program = _ffmpeg()
    if program is None:
        pytest.skip("no ffmpeg on this machine (MP4 is written only where ffmpeg is)")
    monkeypatch.setitem(matplotlib.rcParams, "animation.ffmpeg_path", program)
    mp4 = animate(run_2d, tmp_path / "a.mp4", playback=Playback(size=(641, 481)))
    probe = subprocess.run([program, "-i", str(mp4), "-map", "0:v:0", "-f", "null", "-"],
                           capture_output=True, text=True, check=True).stderr
    frames = int(re.findall(r"frame=\s*(\d+)", probe)[-1])
    h, mi, s = re.search(r"Duration: (\d+):(\d+):([\d.]+)", probe).groups()  # type: ignore
    assert frames == run_2d.sizes["time"]
    assert 3600 * int(h) + 60 * int(mi) + float(s) >= MIN_SECONDS - 0.01
    assert "640x480" in probe  # H.264 wants even sides: rounded down


@pytest.mark.parametrize(("value", "message"), [
    (0, r"\[run\] fps must lie in \[0.1, 50\]"),
    (100, r"\[run\] fps must lie in"),
    ("fast", r"\[run\] fps must be a number"),
])
def test_bad_run_fps_is_one_line(value: Any, message: str) -> None:
    with pytest.raises(ScenarioError, match=message) as err:
        make_scenario(run={"fps": value})
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(("value", "message"), [
    ([10, 10], r"\[run\] size 10x10: each side must lie in \[160, 4096\]"),
    ([800], r"\[run\] size must be \[width, height\]"),
    ([800.5, 600], r"\[run\] size must be \[width, height\]"),
])
def test_bad_run_size_is_one_line(value: Any, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        make_scenario(run={"size": value})


def test_playback_checks_its_values() -> None:
    assert parse_size("960x600", "--size") == (960, 600)
    with pytest.raises(ValueError, match="WIDTHxHEIGHT"):
        parse_size("960", "--size")
    with pytest.raises(ValueError, match="fps must lie"):
        Playback(fps=0.0)
    with pytest.raises(ValueError, match="each side"):
        Playback(size=(100000, 10))


def test_cli_takes_the_run_keys_and_the_options_before_them(tmp_path: Path) -> None:
    pile = tmp_path / "pile.toml"
    pile.write_text(PILE_TOML.replace("save_every = 0.25", "save_every = 0.25\nfps = 25\n"
                                      "size = [400, 300]"))
    gif, out = tmp_path / "a.gif", tmp_path / "a.nc"
    result = CliRunner().invoke(main, ["run", str(pile), "-q", "-o", str(out),
                                       "--animate", str(gif)])
    assert result.exit_code == 0, result.output
    assert _gif(gif) == (5, 200, (400, 300))
    result = CliRunner().invoke(main, ["run", str(pile), "-q", "--animate", str(gif),
                                       "--fps", "10", "--size", "500x320"])
    assert result.exit_code == 0, result.output
    assert _gif(gif) == (5, 500, (500, 320))
    # 'plot' takes them from the result's scenario
    again = tmp_path / "b.gif"
    result = CliRunner().invoke(main, ["plot", str(out), "--animate", str(again)])
    assert result.exit_code == 0, result.output
    assert _gif(again) == (5, 200, (400, 300))


@pytest.mark.parametrize(("args", "message"), [
    (["--fps", "0"], "--fps must lie in [0.1, 50] frames per second, got 0"),
    (["--fps", "quick"], "--fps 'quick': give a number of frames per second"),
    (["--size", "10x10"], "--size 10x10: each side must lie in [160, 4096] pixels"),
    (["--size", "big"], "--size 'big': give WIDTHxHEIGHT in pixels"),
])
def test_bad_fps_and_size_options_are_one_line(tmp_path: Path, args: list[str],
                                               message: str) -> None:
    for command in (["run", "pile", "-q", "--animate", str(tmp_path / "a.gif")],
                    ["example", "pile", "-q", "--out", str(tmp_path)]):
        result = CliRunner().invoke(main, [*command, *args])
        assert result.exit_code == 2
        assert result.output.startswith(f"error: {message}")
        assert result.output.count("\n") == 1
    assert not list(tmp_path.iterdir())
