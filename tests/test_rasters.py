"""Rasters as inputs: GeoTIFF (written here by tifffile, read by grainflow through rasterio) and
ESRI ASCII grids (written here as text), north up, nodata off the table, [grid] from, the CRS
and origin carried into the result."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import TEST_EPSG, write_geotiff
from grainflow.errors import ScenarioError
from grainflow.grids import SINK
from grainflow.io import open_result
from grainflow.rasters import read_raster
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario

#: A yard of 9 x 7 nodes of 0.5 m, its upper-left corner at (500000, 4000010).
LEFT, TOP, CELL, COLS, ROWS = 500000.0, 4000010.0, 0.5, 9, 7


def ramp() -> np.ndarray:
    """Values ``10*row + col`` with row 0 the northernmost."""
    return (10.0 * np.arange(ROWS)[:, None] + np.arange(COLS)[None, :]).astype(np.float32)


def yard(tmp: Path, grid: str = 'from = "yard.tif"', initial: str = "", run: str = "t_end = 0.1"
         ) -> Scenario:
    path = tmp / "yard.toml"
    path.write_text(f'[model]\nname = "discrete"\n[grid]\n{grid}\n[initial]\n{initial}\n'
                    f"[run]\n{run}\n")
    return Scenario.from_toml(path)


def ascii_grid(path: Path, values: np.ndarray, header: dict[str, Any]) -> Path:
    lines = [f"{k} {v}" for k, v in header.items()]
    lines += [" ".join(f"{x:g}" for x in row) for row in values]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_geotiff_is_read_north_up_with_its_place_and_crs(tmp_path: Path) -> None:
    write_geotiff(tmp_path / "r.tif", ramp(), LEFT, TOP, CELL)
    r = read_raster(tmp_path / "r.tif", "here")
    assert r.shape == (ROWS, COLS) and r.cell == CELL
    # grainflow's row k is the raster's row ROWS - 1 - k (y increases)
    np.testing.assert_array_equal(r.values, ramp()[::-1])
    assert r.origin == (LEFT + CELL / 2, TOP - ROWS * CELL + CELL / 2)
    assert r.crs is not None and "UTM zone 33N" in r.crs
    assert r.valid.all()


def test_nodata_cells_are_invalid_and_read_as_zero(tmp_path: Path) -> None:
    data = ramp()
    data[0, :3] = -9999.0  # the north-west corner
    data[3, 4] = np.nan
    write_geotiff(tmp_path / "r.tif", data, LEFT, TOP, CELL, nodata=-9999)
    r = read_raster(tmp_path / "r.tif", "here")
    expected = np.ones((ROWS, COLS), bool)
    expected[ROWS - 1, :3] = False
    expected[ROWS - 4, 4] = False
    np.testing.assert_array_equal(r.valid, expected)
    assert (r.values[~expected] == 0).all()


def test_an_ascii_grid_and_its_prj_are_read_like_a_geotiff(tmp_path: Path) -> None:
    data = ramp().astype(float)
    data[0, 0] = -1.0
    ascii_grid(tmp_path / "r.asc", data, {"ncols": COLS, "nrows": ROWS,
                                         "xllcenter": LEFT + CELL / 2,
                                         "yllcenter": TOP - ROWS * CELL + CELL / 2,
                                         "cellsize": CELL, "NODATA_value": -1})
    (tmp_path / "r.prj").write_text('PROJCS["WGS 84 / UTM zone 33N"]')
    r = read_raster(tmp_path / "r.asc", "here")
    assert r.origin == (LEFT + CELL / 2, TOP - ROWS * CELL + CELL / 2) and r.cell == CELL
    assert r.crs == 'PROJCS["WGS 84 / UTM zone 33N"]'
    assert not r.valid[-1, 0] and r.valid.sum() == ROWS * COLS - 1
    np.testing.assert_array_equal(r.values[:-1], data[::-1][:-1])


def test_grid_from_a_raster_takes_its_extent_cell_origin_crs_and_nodata(tmp_path: Path) -> None:
    data = ramp()
    data[1, :3] = -9999.0  # the second row from the north: grainflow's row ROWS - 2
    write_geotiff(tmp_path / "yard.tif", data, LEFT, TOP, CELL, nodata=-9999)
    sc = yard(tmp_path)
    g = sc.grid
    assert (g.nx, g.ny, g.dx) == (COLS - 1, ROWS - 1, CELL)
    assert g.origin == (LEFT + CELL / 2, TOP - ROWS * CELL + CELL / 2)
    np.testing.assert_allclose(g.x, LEFT + CELL / 2 + CELL * np.arange(COLS), rtol=0, atol=1e-9)
    assert g.crs is not None and "32633" in g.crs
    assert (g.kinds[-2, 1:3] == SINK).all() and g.active[-2, 3]  # nodata: off the table
    assert "from" in sc.to_dict()["grid"] and "length" not in sc.to_dict()["grid"]
    assert Scenario.from_text(sc.to_toml(), base_dir=tmp_path).grid.n == g.n


def test_a_raster_layer_and_masks_sit_on_the_nodes(tmp_path: Path) -> None:
    u = np.zeros((ROWS, COLS), np.float32)
    u[2:5, 3:6] = 0.1
    u[3, 4] = 0.3  # north-up row 3 is grainflow's row ROWS - 4 = 3
    write_geotiff(tmp_path / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    write_geotiff(tmp_path / "u.tif", u, LEFT, TOP, CELL)
    walls = np.zeros((ROWS, COLS), np.float32)
    walls[:, 7] = 1.0
    write_geotiff(tmp_path / "walls.tif", walls, LEFT, TOP, CELL)
    sc = yard(tmp_path, 'from = "yard.tif"\nwalls = "walls.tif"', 'u = "u.tif"')
    u0, _ = sc.initial_state()
    np.testing.assert_array_equal(u0, u[::-1].astype(float))
    assert sc.grid.wall_mask[1:-1, 7].all() and sc.grid.wall_mask.sum() == ROWS
    ds = simulate(sc)
    assert ds["u"].shape[1:] == (ROWS, COLS)


def test_the_result_carries_the_crs_and_origin_as_rioxarray_writes_them(tmp_path: Path) -> None:
    write_geotiff(tmp_path / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    sc = yard(tmp_path, initial='v = "0.01*(abs(x - 500002.25) < 0.3)*(abs(y - 4000008.75) < '
                                '0.3)"')
    for name in ("r.nc", "r.zarr"):
        simulate(sc, out=tmp_path / name)
        ds = open_result(tmp_path / name)
        ref = ds["spatial_ref"]
        assert ref.dims == () and "UTM zone 33N" in ref.attrs["crs_wkt"]
        assert ref.attrs["spatial_ref"] == ref.attrs["crs_wkt"]
        gt = [float(t) for t in ref.attrs["GeoTransform"].split()]
        # y is stored increasing: the geotransform of the arrays as stored
        assert gt == [LEFT, CELL, 0.0, TOP - ROWS * CELL, 0.0, CELL]
        assert ds["u"].attrs["grid_mapping"] == "spatial_ref" == ds["v"].attrs["grid_mapping"]
        assert float(ds["x"][0]) == LEFT + CELL / 2
        assert ds["v"].values[0].sum() > 0  # the expression was evaluated on the world's x, y
    # and rasterio (GDAL) reads the netCDF result's georeference back
    import rasterio

    with rasterio.open(f"netcdf:{tmp_path / 'r.nc'}:u") as src:
        assert src.crs.to_epsg() == TEST_EPSG
        assert src.res == (CELL, CELL)
        assert (src.bounds.left, src.bounds.top) == pytest.approx((LEFT, TOP))


# one line for each bad raster ---------------------------------------------------------------
def _bad(tmp: Path, case: str) -> Scenario:
    ones = np.ones((ROWS, COLS), np.float32)
    if case == "not square":
        write_geotiff(tmp / "yard.tif", ones, LEFT, TOP, CELL, cell_y=0.25)
    elif case == "not square asc":
        ascii_grid(tmp / "yard.asc", ones, {"ncols": COLS, "nrows": ROWS, "xllcorner": 0,
                                            "yllcorner": 0, "dx": 0.5, "dy": 0.25})
        return yard(tmp, 'from = "yard.asc"')
    elif case == "wrong shape":
        write_geotiff(tmp / "u.tif", np.zeros((4, 5), np.float32), LEFT, TOP, CELL)
        return yard(tmp, "length = [1.0, 1.0]\nn = [10, 10]", 'u = "u.tif"')
    elif case == "not a raster":
        (tmp / "yard.tif").write_bytes(b"GIF89a" + bytes(100))
    elif case == "not an ascii grid":
        (tmp / "yard.asc").write_text("hello 1\n")
        return yard(tmp, 'from = "yard.asc"')
    elif case == "asc truncated":
        ascii_grid(tmp / "yard.asc", ones[:3], {"ncols": COLS, "nrows": ROWS, "xllcorner": 0,
                                                "yllcorner": 0, "cellsize": 1})
        return yard(tmp, 'from = "yard.asc"')
    elif case == "rotated":
        t = [CELL, 0.1, 0, LEFT, 0.1, -CELL, 0, TOP, 0, 0, 0, 0, 0, 0, 0, 1]
        write_geotiff(tmp / "yard.tif", ones, 0, 0, 0, transform=t)
    elif case == "three bands":
        write_geotiff(tmp / "yard.tif", np.ones((3, ROWS, COLS), np.float32), LEFT, TOP, CELL)
    elif case == "elsewhere":
        write_geotiff(tmp / "yard.tif", ones, LEFT, TOP, CELL)
        write_geotiff(tmp / "u.tif", 0 * ones, LEFT + 1, TOP, CELL)
        return yard(tmp, initial='u = "u.tif"')
    elif case == "from and length":
        write_geotiff(tmp / "yard.tif", ones, LEFT, TOP, CELL)
        return yard(tmp, 'from = "yard.tif"\nlength = [1.0, 1.0]')
    elif case == "1-D":
        write_geotiff(tmp / "u.tif", ones, LEFT, TOP, CELL)
        return yard(tmp, "n = 8", 'u = "u.tif"')
    elif case == "a folder":
        (tmp / "yard.tif").mkdir()
    return yard(tmp)


BAD = {
    "not square": "has cells that are not square (0.5 along x, 0.25 along y)",
    "not square asc": "has cells that are not square (0.5 along x, 0.25 along y)",
    "wrong shape": "u.tif' is a raster of 5 x 4 cells of 0.5, the grid needs 11 x 11",
    "not a raster": "yard.tif' is not a GeoTIFF (it starts with b'GIF8')",
    "not an ascii grid": "is not an ESRI ASCII grid (it starts with b'hello 1\\n', not 'ncols')",
    "asc truncated": "holds 27 values, its header declares 9 x 7 = 63",
    "rotated": "is rotated (its geotransform has the terms 0.1, 0.1); give a north-up raster",
    "three bands": "holds 3 bands; give a raster of one band",
    "elsewhere": "has cells of 0.5 from (500001.25, 4000006.75), the grid's are of 0.5 from "
                 "(500000.25, 4000006.75)",
    "from and length": "[grid] from takes length and n from the raster; give from or length, "
                       "not both",
    "1-D": "[initial] u: a raster is for 2-D tables",
    "a folder": "yard.tif' is a folder, not a regular file",
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_raster_is_one_line_saying_what(tmp_path: Path, case: str) -> None:
    with pytest.raises(ScenarioError) as info:
        _bad(tmp_path, case)
    message = str(info.value)
    assert "\n" not in message
    assert BAD[case] in message, message


def test_a_geotiff_without_rasterio_says_what_to_install(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    write_geotiff(tmp_path / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    monkeypatch.setitem(sys.modules, "rasterio", None)
    with pytest.raises(ScenarioError, match=r"needs rasterio: pip install 'grainflow\[geo\]'"):
        yard(tmp_path)


def test_a_source_raster_pours_where_it_says_and_its_nodata_is_off_the_table(
        tmp_path: Path) -> None:
    write_geotiff(tmp_path / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    f = np.zeros((ROWS, COLS), np.float32)
    f[3, 4] = 0.5
    f[1, 1] = -1.0  # nodata
    write_geotiff(tmp_path / "f.tif", f, LEFT, TOP, CELL, nodata=-1)
    (tmp_path / "yard.toml").write_text('[grid]\nfrom = "yard.tif"\n[source]\nf = "f.tif"\n'
                                        "[run]\nt_end = 0.5\n")
    sc = Scenario.from_toml(tmp_path / "yard.toml")
    poured = sc.source().at(0.0)
    assert poured[ROWS - 4, 4] == 0.5 and poured.sum() == 0.5
    assert sc.grid.kinds[ROWS - 2, 1] == SINK and sc.grid.active[ROWS - 2, 2]
    ds = simulate(sc)
    assert float(ds["inflow"][-1]) == pytest.approx(0.5 * CELL**2 * 0.5)


def test_from_replaces_length_and_n_in_an_override_and_back(tmp_path: Path) -> None:
    write_geotiff(tmp_path / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    plain = yard(tmp_path, "length = [1.0, 0.5]\nn = [10, 5]")
    placed = plain.with_overrides({"grid.from": str(tmp_path / "yard.tif")})
    assert placed.grid.n == (COLS - 1, ROWS - 1) and placed.grid.georeferenced
    back = placed.with_overrides({"grid.n": [10, 5], "grid.length": [1.0, 0.5]})
    assert back.grid.n == (10, 5) and not back.grid.georeferenced
