"""Shared fixtures and helpers: a seeded random generator, floating-point errors raised, small
scenarios, random admissible states in 1-D and 2-D."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from grainflow.grids import ACTIVE, SINK, WALL, Grid2D
from grainflow.reference.discrete import neighbours
from grainflow.scenarios import Scenario


@pytest.fixture(autouse=True)
def _raise_on_fp_errors() -> Iterator[None]:
    old = np.seterr(all="raise")
    yield
    np.seterr(**old)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)


#: A small 1-D pile as a scenario file's text.
PILE_TOML = """
[model]
name = "discrete"
[grid]
n = 50
[initial]
u = "0.8*minimum(x, 1 - x)"
v = "0.01*(x > 0.3)*(x < 0.7)"
[run]
t_end = 1.0
save_every = 0.25
"""


def make_scenario(**sections: dict[str, Any]) -> Scenario:
    """A small valid 1-D scenario with the given sections replaced key by key."""
    data: dict[str, dict[str, Any]] = {
        "model": {"name": "discrete", "alpha": 1.0, "beta": 1.0, "gamma": 1.0},
        "grid": {"length": 1.0, "n": 50},
        "initial": {"u": "0.8*minimum(x, 1 - x)", "v": "0.01*(x > 0.3)*(x < 0.7)"},
        "run": {"t_end": 1.0, "save_every": 0.25},
    }
    if "save_at" in sections.get("run", {}):
        del data["run"]["save_every"]
    for name, body in sections.items():
        data.setdefault(name, {}).update(body)
    return Scenario.from_dict(data)


@pytest.fixture
def small() -> Scenario:
    return make_scenario()


# --- random admissible states (1-D, 2-D) --------------------------------------------------


def admissible_pile(heights: np.ndarray, alpha: float, dx: float) -> np.ndarray:
    """The largest alpha-Lipschitz function below ``heights`` that vanishes at both edges."""
    n = heights.size - 1
    h = heights.copy()
    h[0] = h[-1] = 0.0
    x = dx * np.arange(n + 1)
    return np.min(h[None, :] + alpha * np.abs(x[:, None] - x[None, :]), axis=1)


def random_state(rng: np.random.Generator, n: int, alpha: float = 1.0,
                 ties: bool = False) -> tuple[np.ndarray, np.ndarray]:
    dx = 1.0 / n
    heights = rng.uniform(0, 0.6, n + 1)
    if ties:  # plateaus, exact critical slopes and equal drops on both sides
        heights = np.round(heights / dx) * dx
    u = admissible_pile(heights, alpha, dx)
    v = rng.uniform(0, 0.05, n + 1) * (rng.uniform(size=n + 1) < 0.7)
    v[0] = v[-1] = 0.0
    return u, v


def relax_2d(values: np.ndarray, kinds: np.ndarray) -> np.ndarray:
    """Smallest field <= values with steps of at most 1 between non-wall neighbours, 0 on sinks."""
    g = np.where(kinds == SINK, 0.0, values).astype(float)
    g[kinds == WALL] = np.inf
    for _ in range(g.size):
        inner = g[1:-1, 1:-1]
        bound = np.minimum.reduce([n + 1.0 for n in neighbours(g)])
        new = np.where(kinds[1:-1, 1:-1] == ACTIVE, np.minimum(inner, bound), inner)
        if np.array_equal(new, inner):
            break
        g[1:-1, 1:-1] = new
    g[kinds == WALL] = 0.0
    return g


def random_grid(rng: np.random.Generator, nx: int = 23, ny: int = 17) -> Grid2D:
    """A table with a random round hole, random walls, and square cells."""
    x = np.linspace(0, 1, nx + 1)[None, :]
    y = np.linspace(0, ny / nx, ny + 1)[:, None]
    table = (x - 0.5) ** 2 + (y - 0.35) ** 2 < 0.6**2
    table &= (x - rng.uniform(0.2, 0.8)) ** 2 + (y - 0.4) ** 2 > 0.1**2
    walls = rng.random((ny + 1, nx + 1)) < 0.05
    return Grid2D(1.0, ny / nx, nx, ny, table=table, walls=walls)


def random_state_2d(
    rng: np.random.Generator, grid: Grid2D, alpha: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An admissible state: u on a quantised relief (many ties, critical slopes), v, f >= 0."""
    kinds = grid.kinds
    relief = relax_2d(rng.integers(0, 8, grid.shape).astype(float), kinds)
    u = alpha * grid.dx * relief * rng.choice([1.0, 0.5, 0.25])
    if rng.random() < 0.5:  # off the lattice of heights as well
        u = np.minimum(u, alpha * grid.dx * relax_2d(rng.uniform(0, 8, grid.shape), kinds))
    active = kinds == ACTIVE
    v = np.where(active & (rng.random(grid.shape) < 0.7), rng.uniform(0, 0.05, grid.shape), 0.0)
    f = np.where(rng.random(grid.shape) < 0.3, rng.uniform(0, 2, grid.shape), 0.0)
    return np.where(active, u, 0.0), v, f


# --- rasters, written by tifffile (independent of grainflow's reader, rasterio) -------------
#: The EPSG code of the test rasters' CRS (WGS 84 / UTM zone 33N).
TEST_EPSG = 32633


def write_geotiff(path: Any, data: np.ndarray, left: float, top: float, cell: float,
                  cell_y: float | None = None, nodata: float | None = None,
                  epsg: int | None = TEST_EPSG, transform: list[float] | None = None) -> Any:
    """A GeoTIFF of ``data`` (first row north) with its upper-left corner at ``(left, top)``,
    cells of ``cell`` by ``cell_y`` and the projected CRS ``epsg``; ``transform`` gives a full
    4 x 4 model transformation instead (a rotated raster)."""
    import tifffile

    keys = [1, 1, 0, 2, 1024, 0, 1, 1, 1025, 0, 1, 1]
    if epsg is not None:
        keys[3] = 3
        keys += [3072, 0, 1, epsg]
    tags: list[tuple[int, str, int, Any]] = [(34735, "H", len(keys), keys)]
    if transform is not None:
        tags.append((34264, "d", 16, transform))
    else:
        cy = cell if cell_y is None else cell_y
        tags += [(33550, "d", 3, (cell, cy, 0.0)), (33922, "d", 6, (0, 0, 0, left, top, 0))]
    if nodata is not None:
        tags.append((42113, "s", 0, f"{nodata:g}"))
    bands = {"planarconfig": "separate"} if data.ndim == 3 else {}  # (bands, rows, columns)
    tifffile.imwrite(path, data, extratags=tags, photometric="minisblack", **bands)
    return path
