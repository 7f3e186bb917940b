"""The report page: one self-contained HTML file per run (or a comparison), opened in headless
Chromium -- the plot renders, the slider changes it, the hover reads u, v and u+v, and the page
loads with the network off."""

from __future__ import annotations

import json
import time
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from chromium import Chromium, find_chromium
from conftest import make_scenario
from grainflow.cli import main
from grainflow.io import write
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario

pytest.importorskip("plotly", reason="the report needs plotly: pip install 'grainflow[report]'")

from grainflow.report import write_report

needs_chromium = pytest.mark.skipif(
    find_chromium() is None,
    reason="chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")

CONE_2D = {
    "model": {"name": "discrete-conservative"},
    "grid": {"length": [1.0, 1.0], "n": [24, 24]},
    "source": {"f": "4*((x - 0.5)**2 + (y - 0.5)**2 < 0.01)"},
    "run": {"t_end": 0.6, "save_every": 0.1},
}


@pytest.fixture(scope="module")
def pages(tmp_path_factory: Any) -> dict[str, Path]:
    """A 1-D report, a comparison of two 1-D models, a 2-D report, and their results."""
    folder = tmp_path_factory.mktemp("report")
    one = simulate(make_scenario(run={"t_end": 1.0, "save_every": 0.125}))
    other = simulate(make_scenario(model={"name": "discrete-conservative"},
                                   run={"t_end": 1.0, "save_every": 0.125}))
    flat = simulate(Scenario.from_dict(CONE_2D, name="cone"))
    out = {"1d.nc": write(one, folder / "pile-discrete.nc"),
           "other.nc": write(other, folder / "pile-conservative.nc"),
           "2d.nc": write(flat, folder / "cone.nc")}
    out["1d"] = write_report([one], folder / "one.html", names=["pile"])
    out["both"] = write_report([one, other], folder / "both.html", names=["paper", "flux"])
    out["2d"] = write_report([flat], folder / "cone.html", names=["cone"])
    return out


class _Links(HTMLParser):
    """Every address an element of the page would load (src, href, data, srcset, poster)."""

    def __init__(self) -> None:
        super().__init__()
        self.found: list[tuple[str, str]] = []
        self.scripts = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.scripts += tag == "script"
        for name, value in attrs:
            if name in ("src", "href", "data", "srcset", "poster", "action") and value:
                self.found.append((tag, value))


@pytest.mark.parametrize("which", ["1d", "both", "2d"])
def test_the_page_is_one_file_that_loads_nothing_from_outside(pages: dict[str, Path],
                                                              which: str) -> None:
    text = pages[which].read_text(encoding="utf-8")
    links = _Links()
    links.feed(text)
    outside = [(t, v[:40]) for t, v in links.found
               if not (v.startswith(("data:", "#")) or (t == "a" and v.startswith("#")))]
    assert not outside
    assert links.scripts >= 2  # plotly.js inlined, and a script per view
    for part in ('id="explore"', 'id="summary"', 'id="ledger"', 'id="figures"',
                 'id="scenario"', "Plotly.newPlot", "mass - mass(0) - inflow + outflow"):
        assert part in text, part
    assert text.count("data:image/png;base64,") >= (2 if which == "2d" else 3)


def test_the_page_carries_the_scenario_and_the_summary(pages: dict[str, Path]) -> None:
    text = pages["both"].read_text(encoding="utf-8")
    assert "[model]" in text and 'name = &quot;discrete-conservative&quot;' in text
    assert text.count("Property 5.4 (u never falls)") == 1  # one table, a column per result
    assert "<th>paper</th><th>flux</th>" in text


def _plot_ready(tab: Any, kind: str) -> None:
    tab.wait_for(f"document.querySelectorAll('.js-plotly-plot').length > 0 && "
                 f"document.querySelectorAll('{kind}').length > 0")


def _slide_to_start(tab: Any) -> None:
    tab.evaluate("document.getElementById('explore').scrollIntoView()")
    rail = json.loads(tab.evaluate(
        "JSON.stringify(document.querySelector('.slider-rail-rect').getBoundingClientRect())"))
    tab.click(rail["x"] + 2, rail["y"] + rail["height"] / 2)


_LINE = ("Array.from(document.querySelectorAll('.scatterlayer .trace path.js-line'))"
         ".map(p => p.getAttribute('d')).join('|')")
_ACTIVE = "document.querySelector('.js-plotly-plot').layout.sliders[0].active"
_VALUE = "document.querySelector('.slider-container text.slider-label').textContent"


@needs_chromium
def test_the_profiles_render_and_the_slider_moves_them(pages: dict[str, Path],
                                                       tmp_path: Path) -> None:
    with Chromium() as browser:
        tab = browser.open(pages["1d"].as_uri())
        _plot_ready(tab, ".scatterlayer .trace path.js-line")
        before = tab.evaluate(_LINE)
        assert tab.evaluate(_ACTIVE) == 8 and tab.evaluate(_VALUE) == "t = 1"  # the end
        drawn = before.split("|")  # u, u+v and v: curves, not empty paths
        assert len(drawn) == 3 and all(d.startswith("M") and d.count("L") >= 3 for d in drawn)
        _slide_to_start(tab)
        tab.wait_for(f"{_ACTIVE} === 0")
        tab.wait_for(f"{_LINE} !== {json.dumps(before)}")
        assert tab.evaluate(_VALUE) == "t = 0"
        tab.screenshot(tmp_path / "page.png")


@needs_chromium
def test_the_map_renders_the_slider_moves_it_and_the_hover_reads_the_layers(
        pages: dict[str, Path]) -> None:
    image = "document.querySelector('.heatmaplayer image').getAttribute('href')"
    with Chromium() as browser:
        tab = browser.open(pages["2d"].as_uri())
        _plot_ready(tab, ".heatmaplayer image")
        before = tab.evaluate(image)
        assert before.startswith("data:image/png") and tab.evaluate(_ACTIVE) == 6
        _slide_to_start(tab)
        tab.wait_for(f"{_ACTIVE} === 0")
        # the map is drawn again: its image is replaced (and for a moment not there)
        tab.wait_for("(() => { const e = document.querySelector('.heatmaplayer image'); "
                     f"return e !== null && e.getAttribute('href') !== {json.dumps(before)}; }})()")
        box = json.loads(tab.evaluate(
            "JSON.stringify(document.querySelector('.heatmaplayer image')"
            ".getBoundingClientRect())"))
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        for _ in range(3):
            tab.send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y})
            time.sleep(0.3)
            x += 1
        hover = tab.wait_for("(document.querySelector('.hoverlayer') || {}).textContent")
        assert "u = " in hover and "v = " in hover and "u+v = " in hover


@needs_chromium
def test_the_page_loads_with_the_network_off(pages: dict[str, Path]) -> None:
    refuse = ("--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>",
              "--host-resolver-rules=MAP * ~NOTFOUND")
    with Chromium(extra=refuse) as browser:
        for which, kind in (("both", ".scatterlayer .trace"), ("2d", ".heatmaplayer image")):
            tab = browser.open(pages[which].as_uri())
            _plot_ready(tab, kind)
        asked = browser.requests()
        assert asked and all(u.startswith(("file://", "data:", "about:")) for u in asked), [
            u[:60] for u in asked if not u.startswith(("file://", "data:", "about:"))]


def test_cli_report_writes_one_page_and_refuses_bad_input(pages: dict[str, Path],
                                                          tmp_path: Path,
                                                          monkeypatch: Any) -> None:
    out = tmp_path / "r.html"
    result = CliRunner().invoke(main, ["report", str(pages["1d.nc"]), str(pages["other.nc"]),
                                       "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text(encoding="utf-8").count("Comparison of pile-discrete, "
                                                 "pile-conservative") >= 1
    for args, message in (
        ([str(tmp_path / "missing.nc")], "no such file or folder"),
        ([str(pages["1d.nc"]), "--out", str(tmp_path / "r.txt")],
         "reports are written as .html or .htm"),
        ([str(pages["1d"])], "not a netCDF file"),
    ):
        result = CliRunner().invoke(main, ["report", *args, "--out", str(tmp_path / "x.html")]
                                    if "--out" not in args else ["report", *args])
        assert result.exit_code == 2 and message in result.output
        assert result.output.count("\n") == 1 and "Traceback" not in result.output
    import grainflow.report

    monkeypatch.setattr(grainflow.report, "missing_plotly",
                        lambda: "the report's interactive views need plotly, which is not "
                                "installed: pip install 'grainflow[report]'")
    result = CliRunner().invoke(main, ["report", str(pages["1d.nc"]),
                                       "--out", str(tmp_path / "y.html")])
    assert result.exit_code == 2 and "pip install 'grainflow[report]'" in result.output
    assert not (tmp_path / "y.html").exists() and not (tmp_path / "x.html").exists()
