"""grainflow export: every file read back with a reader other than the one that wrote it
(GeoTIFF: tifffile; ASCII grid: rasterio; STL: trimesh; VTK: the vtk library; CSV: numpy),
values, geotransform and CRS checked against the result."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

import grainflow
from conftest import PILE_TOML, TEST_EPSG, write_geotiff
from grainflow.cli import main
from grainflow.errors import ExportError
from grainflow.io import open_result
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario

#: A yard of 25 x 17 nodes of 0.5 m in UTM zone 33N; a conveyor pours onto its middle.
LEFT, TOP, CELL, COLS, ROWS = 400000.0, 5000008.5, 0.5, 25, 17
YARD = f"""
[model]
name = "discrete-conservative"
[grid]
from = "yard.tif"
[source]
f = "0.4*(abs(x - {LEFT + 6.25}) < 0.6)*(abs(y - {TOP - 4.25}) < 0.6)"
[run]
t_end = 6.0
save_every = 1.5
"""


@pytest.fixture(scope="module")
def yard(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """The result of a run on the yard (a .nc file) and its dataset."""
    tmp = tmp_path_factory.mktemp("yard")
    write_geotiff(tmp / "yard.tif", np.ones((ROWS, COLS), np.float32), LEFT, TOP, CELL)
    (tmp / "yard.toml").write_text(YARD)
    simulate(Scenario.from_toml(tmp / "yard.toml"), out=tmp / "yard.nc")
    ds = open_result(tmp / "yard.nc")
    assert float(ds["volume"][-1]) > 1.0 and ds["steps"].values[-1] > 10  # a real pile
    return tmp / "yard.nc", ds


@pytest.fixture(scope="module")
def line(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1-D result."""
    tmp = tmp_path_factory.mktemp("line")
    (tmp / "pile.toml").write_text(PILE_TOML)
    simulate(Scenario.from_toml(tmp / "pile.toml"), out=tmp / "pile.nc")
    return tmp / "pile.nc"


def surface(ds: Any, j: int = -1) -> np.ndarray:
    return np.asarray(ds["u"][j].values + ds["v"][j].values)


def invoke(args: list[str]) -> Any:
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result


def one_line(result: Any) -> str:
    lines = [x for x in result.output.splitlines() if x.strip()]
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith("error: ") and "Traceback" not in result.output
    return lines[0]


# rasters --------------------------------------------------------------------------------------
@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_a_geotiff_holds_the_frame_north_up_with_the_runs_place(
        yard: tuple[Path, Any], tmp_path: Path, dtype: str) -> None:
    import tifffile

    path, ds = yard
    out = tmp_path / "pile.tif"
    result = invoke(["export", path, "--to", out, "--dtype", dtype])
    assert result.exit_code == 0, result.output
    assert f"at t={float(ds.time[-1]):g} (the last saved frame)" in result.output
    with tifffile.TiffFile(out) as tif:
        page = tif.pages[0]
        values = page.asarray()
        scale = page.tags["ModelPixelScaleTag"].value
        tie = page.tags["ModelTiepointTag"].value
        epsg = tif.geotiff_metadata["ProjectedCSTypeGeoKey"]
    assert values.dtype == np.dtype(dtype)
    np.testing.assert_array_equal(values, surface(ds)[::-1].astype(dtype))  # north up
    assert tuple(scale[:2]) == (CELL, CELL)
    # the upper-left corner of the upper-left cell: the yard's own
    assert tuple(tie[:5]) == (0, 0, 0, LEFT, TOP)
    assert int(epsg) == TEST_EPSG


def test_an_ascii_grid_and_its_prj_hold_the_frame(yard: tuple[Path, Any], tmp_path: Path) -> None:
    import rasterio
    from rasterio.transform import Affine

    path, ds = yard
    out = tmp_path / "pile.asc"
    result = invoke(["export", path, "--to", out, "--time", "2", "--field", "u",
                     "--dtype", "float64"])
    assert result.exit_code == 0, result.output
    assert "standing layer u at t=1.5 (the saved frame nearest t=2)" in result.output
    # GDAL reads an ASCII grid as float32 unless told
    with rasterio.Env(AAIGRID_DATATYPE="Float64"), rasterio.open(out) as src:
        values = src.read(1)
        assert src.transform == Affine(CELL, 0, LEFT, 0, -CELL, TOP)
        assert src.crs.to_epsg() == TEST_EPSG
    np.testing.assert_array_equal(values, ds["u"].sel(time=1.5).values[::-1])


def test_an_exported_geotiff_is_a_scenarios_grid_and_layer_again(yard: tuple[Path, Any],
                                                                  tmp_path: Path) -> None:
    path, ds = yard
    grainflow.export(path, tmp_path / "u.tif", field="u", dtype="float64")
    (tmp_path / "again.toml").write_text(
        '[grid]\nfrom = "u.tif"\n[initial]\nu = "u.tif"\n[run]\nt_end = 1\n')
    sc = Scenario.from_toml(tmp_path / "again.toml")
    np.testing.assert_array_equal(sc.grid.x, ds["x"].values)
    np.testing.assert_array_equal(sc.grid.y, ds["y"].values)
    assert sc.grid.crs is not None and "UTM zone 33N" in sc.grid.crs
    np.testing.assert_array_equal(sc.initial_state()[0], ds["u"][-1].values)


# the solid ------------------------------------------------------------------------------------
def test_the_stl_is_a_closed_solid_of_the_results_volume(yard: tuple[Path, Any],
                                                         tmp_path: Path) -> None:
    import trimesh

    path, ds = yard
    for j, t in enumerate(ds.time.values[1:], start=1):
        out = tmp_path / f"pile{j}.stl"
        result = invoke(["export", path, "--to", out, "--time", float(t)])
        assert result.exit_code == 0, result.output
        mesh = trimesh.load(out)
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
        volume = float(ds["volume"][j])
        assert abs(mesh.volume - volume) <= 0.01 * volume, (mesh.volume, volume)
        h = surface(ds, j)
        assert mesh.bounds[1][2] == pytest.approx(h.max(), rel=1e-6)  # the top of the pile
        assert mesh.bounds[0][2] == 0.0  # on the table


def pile_dataset(h: np.ndarray, dx: float = 0.25) -> xr.Dataset:
    ny, nx = h.shape
    return xr.Dataset({"u": (("time", "y", "x"), h[None]), "v": (("time", "y", "x"), 0 * h[None])},
                      coords={"time": [0.0], "x": dx * np.arange(nx), "y": dx * np.arange(ny)})


def test_the_solid_of_a_pyramid_has_its_exact_volume(tmp_path: Path) -> None:
    import trimesh

    k, i = np.meshgrid(np.arange(21), np.arange(31), indexing="ij")
    h = np.maximum(0.0, 2.0 - 0.25 * np.maximum(abs(i - 15), abs(k - 10)))  # zero at 8 cells
    done = grainflow.export(pile_dataset(h), tmp_path / "p.stl")
    mesh = trimesh.load(tmp_path / "p.stl")
    assert mesh.is_watertight and mesh.is_volume
    exact = 0.25**2 * h.sum()  # the piecewise-linear pyramid: dx^2 times the sum
    assert mesh.volume == pytest.approx(exact, rel=1e-6)
    assert f"volume {exact:.6g}" in done.notes[0]


def test_a_solid_that_pinches_says_so(tmp_path: Path) -> None:
    import trimesh

    h = np.zeros((9, 11))
    h[2:7, 2:5] = 0.5
    h[2:7, 6:9] = 0.5  # two piles with one column of zeros between them
    done = grainflow.export(pile_dataset(h), tmp_path / "p.stl")
    assert any("pinches to no thickness along 4 edges" in n for n in done.notes), done.notes
    assert not trimesh.load(tmp_path / "p.stl").is_watertight  # as said


# VTK ------------------------------------------------------------------------------------------
def _vtk_arrays(grid: Any) -> dict[str, np.ndarray]:
    from vtk.util.numpy_support import vtk_to_numpy

    data = grid.GetPointData()
    out = {data.GetArrayName(j): vtk_to_numpy(data.GetArray(j))
           for j in range(data.GetNumberOfArrays())}
    out["points"] = vtk_to_numpy(grid.GetPoints().GetData())
    fields = grid.GetFieldData()
    for j in range(fields.GetNumberOfArrays()):
        out[fields.GetArrayName(j)] = vtk_to_numpy(fields.GetArray(j))
    dims = [0, 0, 0]
    grid.GetDimensions(dims)
    out["dims"] = np.array(dims)
    return out


def _read_vts(path: Path) -> dict[str, np.ndarray]:
    import vtk

    reader = vtk.vtkXMLStructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    return _vtk_arrays(reader.GetOutput())


def _check_frame(arrays: dict[str, np.ndarray], ds: Any, j: int, time_name: str) -> None:
    assert list(arrays["dims"]) == [COLS, ROWS, 1]
    yy, xx = np.meshgrid(ds["y"].values, ds["x"].values, indexing="ij")
    np.testing.assert_array_equal(arrays["points"][:, 0], xx.ravel())
    np.testing.assert_array_equal(arrays["points"][:, 1], yy.ravel())
    for name in ("u", "v"):
        np.testing.assert_array_equal(arrays[name], ds[name][j].values.ravel())
    np.testing.assert_array_equal(arrays["surface"], surface(ds, j).ravel())
    assert float(arrays[time_name][0]) == float(ds.time[j])


@pytest.mark.parametrize("suffix", [".vts", ".vtk"])
def test_a_vtk_grid_holds_one_frame(yard: tuple[Path, Any], tmp_path: Path, suffix: str) -> None:
    import vtk

    path, ds = yard
    out = tmp_path / f"pile{suffix}"
    assert invoke(["export", path, "--to", out, "--time", "3.1"]).exit_code == 0
    if suffix == ".vts":
        arrays = _read_vts(out)
    else:
        reader = vtk.vtkStructuredGridReader()
        reader.SetFileName(str(out))
        reader.ReadAllScalarsOn()  # as ParaView does
        reader.Update()
        arrays = _vtk_arrays(reader.GetOutput())
    _check_frame(arrays, ds, 2, "TimeValue" if suffix == ".vts" else "TIME")


def test_a_pvd_collection_holds_every_frame(yard: tuple[Path, Any], tmp_path: Path) -> None:
    path, ds = yard
    out = tmp_path / "pile.pvd"
    assert invoke(["export", path, "--to", out]).exit_code == 0
    sets = ET.parse(out).getroot().find("Collection").findall("DataSet")  # type: ignore[union-attr]
    assert [float(s.get("timestep")) for s in sets] == list(ds.time.values)
    for j, s in enumerate(sets):
        _check_frame(_read_vts(tmp_path / s.get("file")), ds, j, "TimeValue")
    # again, over the first: the folder of frames is replaced
    assert invoke(["export", path, "--to", out]).exit_code == 0
    assert len(list((tmp_path / "pile").iterdir())) == ds.sizes["time"]


# CSV ------------------------------------------------------------------------------------------
def test_the_diagnostics_csv_has_a_row_per_frame_and_units_from_the_result(
        yard: tuple[Path, Any], tmp_path: Path) -> None:
    _, ds = yard
    ds = ds.copy()
    ds["volume"].attrs["units"] = "m3"  # units flow from the result's attributes
    grainflow.export(ds, tmp_path / "d.csv")
    header = (tmp_path / "d.csv").read_text().splitlines()[0].split(",")
    # a nondimensional result (units "1") names its scale; a unit set on a variable wins
    assert ds["time"].attrs["units"] == "1" and ds["mass"].attrs["units"] == "1"
    assert header[0] == f"time [{ds['time'].attrs['scale']}]" == "time [T]"
    assert "volume [m3]" in header and "mass [L3]" in header
    values = np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=1)
    assert values.shape == (ds.sizes["time"], len(header))
    for col, name in enumerate(h.split(" [")[0] for h in header):
        np.testing.assert_array_equal(values[:, col], ds[name].values)


def test_a_1d_result_exports_csv_and_a_profile_and_refuses_the_rest(line: Path,
                                                                    tmp_path: Path) -> None:
    ds = open_result(line)
    assert invoke(["export", line, "--to", tmp_path / "d.csv"]).exit_code == 0
    assert np.loadtxt(tmp_path / "d.csv", delimiter=",", skiprows=1).shape[0] == ds.sizes["time"]
    result = invoke(["export", line, "--to", tmp_path / "p.csv", "--profile", "--time", "0.3"])
    assert "at t=0.25 (the saved frame nearest t=0.3)" in result.output
    header = (tmp_path / "p.csv").read_text().splitlines()[0]
    assert header.startswith("time [") and ",x [" in header and ",surface [" in header
    prof = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(prof[:, 1], ds["x"].values)
    np.testing.assert_array_equal(prof[:, 2], ds["u"].sel(time=0.25).values)
    np.testing.assert_array_equal(prof[:, 4], prof[:, 2] + prof[:, 3])
    before = sorted(tmp_path.iterdir())
    for suffix in (".tif", ".asc", ".stl", ".vts", ".vtk", ".pvd"):
        message = one_line(invoke(["export", line, "--to", tmp_path / f"p{suffix}"]))
        assert f"{suffix} needs a 2-D result; a 1-D result exports .csv" in message
    assert sorted(tmp_path.iterdir()) == before  # nothing written


# libraries that are missing, requests that are wrong -------------------------------------------
@pytest.mark.parametrize(("suffix", "module", "needs"),
                         [(".tif", "rasterio", "rasterio"), (".stl", "stl", "numpy-stl")])
def test_a_missing_library_is_one_line_saying_what_to_install(
        yard: tuple[Path, Any], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, suffix: str,
        module: str, needs: str) -> None:
    path, _ = yard
    monkeypatch.setitem(sys.modules, module, None)
    message = one_line(invoke(["export", path, "--to", tmp_path / f"p{suffix}"]))
    assert f"needs {needs}: pip install 'grainflow[geo]'" in message
    assert not list(tmp_path.iterdir())
    with pytest.raises(ExportError, match="grainflow"):
        grainflow.export(path, tmp_path / f"p{suffix}")


def test_a_wrong_request_is_one_line(yard: tuple[Path, Any], tmp_path: Path) -> None:
    path, _ = yard
    assert "exports are written as .tif" in one_line(
        invoke(["export", path, "--to", tmp_path / "p.png"]))
    assert "no such file" in one_line(invoke(["export", tmp_path / "no.nc", "--to",
                                              tmp_path / "p.tif"]))
    assert "not a netCDF file" in one_line(invoke(["export", Path(__file__), "--to",
                                                   tmp_path / "p.tif"]))
    with pytest.raises(ExportError, match="give one of u, v, surface"):
        grainflow.export(path, tmp_path / "p.tif", field="w")
    with pytest.raises(ExportError, match="give a finite time"):
        grainflow.export(path, tmp_path / "p.tif", time=float("nan"))
    assert not list(tmp_path.iterdir())
