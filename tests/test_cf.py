"""Results as other tools read them: CF-1.10 attributes, units that cf_units and pint parse to
the right dimension (with and without ``[units]``), the axes cf_xarray finds, the table and
wall masks, compression, figure labels in the run's units."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import make_scenario
from grainflow.cli import main
from grainflow.fields import label
from grainflow.io import open_result, write
from grainflow.run.simulation import simulate
from grainflow.scenarios import Scenario
from grainflow.units import LENGTH_UNITS, TIME_UNITS

cf_units = pytest.importorskip("cf_units")
cf_xarray = pytest.importorskip("cf_xarray")
pytest.importorskip("pint")
from cf_xarray.units import units as ureg  # noqa: E402  (pint, with CF's unit syntax)

#: The dimension of every variable of a result as powers of (length, time), written out here
#: independently of grainflow's table: 1-D and 2-D where they differ.
EXPECTED: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    "u": ((1, 0), (1, 0)), "v": ((1, 0), (1, 0)), "x": ((1, 0), (1, 0)), "y": ((1, 0), (1, 0)),
    "time": ((0, 1), (0, 1)), "max_height": ((1, 0), (1, 0)),
    "mass": ((2, 0), (3, 0)), "inflow": ((2, 0), (3, 0)), "outflow": ((2, 0), (3, 0)),
    "ledger_error": ((2, 0), (3, 0)), "footprint": ((2, 0), (2, 0)),
    "volume": ((3, 0), (3, 0)), "max_slope": ((0, 0), (0, 0)), "steps": ((0, 0), (0, 0)),
    "steepest_slope": ((0, 0), (0, 0)), "table": ((0, 0), (0, 0)), "walls": ((0, 0), (0, 0)),
}
SI = {(1, 0): "m", (0, 1): "s", (2, 0): "m2", (3, 0): "m3", (1, -1): "m s-1"}


def _two_d(**sections: dict[str, Any]) -> Scenario:
    data: dict[str, dict[str, Any]] = {
        "grid": {"length": [1.0, 0.75], "n": [12, 9], "walls": "x < 0.1"},
        "source": {"f": "(x > 0.4)*(x < 0.6)*(y > 0.3)*(y < 0.5)"},
        "run": {"t_end": 0.3, "save_every": 0.1},
    }
    for name, body in sections.items():
        data.setdefault(name, {}).update(body)
    return Scenario.from_dict(data)


UNITS = {"units": {"length": "m", "time": "s"}}
SCENARIOS = {
    "1-D": lambda **kw: make_scenario(source={"f": "0.1*(x > 0.4)*(x < 0.6)"}, **kw),
    "2-D": _two_d,
}


def _check_dimension(text: str, power: tuple[int, int], length: str, time: str) -> None:
    """``text`` is the unit of ``length**a * time**b`` for cf_units and for pint."""
    unit = cf_units.Unit(text)
    a, b = power
    if power == (0, 0):
        assert unit.is_dimensionless(), text
        assert ureg.parse_units(text).dimensionless, text
        return
    ref = cf_units.Unit(f"{length}^{a} {time}^{b}")
    assert unit.is_convertible(ref) and unit.convert(1.0, ref) == pytest.approx(1.0), text
    si = cf_units.Unit(SI.get(power, f"m^{a} s^{b}"))
    assert unit.is_convertible(si), text
    dims = ureg.parse_units(text).dimensionality
    assert dict(dims) == {k: v for k, v in (("[length]", a), ("[time]", b)) if v}, text


@pytest.mark.parametrize("kind", ["1-D", "2-D"])
@pytest.mark.parametrize("suffix", [".nc", ".zarr"])
def test_every_units_attribute_parses_to_its_dimension(kind: str, suffix: str,
                                                       tmp_path: Path) -> None:
    ndim = 2 if kind == "2-D" else 1
    for length, time in (("m", "s"), ("ft", "min")):
        sc = SCENARIOS[kind](units={"length": length, "time": time})
        path = tmp_path / f"{length}{suffix}"
        simulate(sc, out=path)
        ds = open_result(path)
        names = [str(n) for n in ds.variables]
        assert set(names) <= set(EXPECTED) and {"u", "v", "mass", "time", "x"} <= set(names)
        for name in names:
            _check_dimension(ds[name].attrs["units"], EXPECTED[name][ndim - 1], length, time)
        assert (ds.attrs["length_units"], ds.attrs["time_units"]) == (length, time)
    assert ds["u"].attrs["units"] == "ft" and ds["mass"].attrs["units"] == f"ft{ndim + 1}"


@pytest.mark.parametrize("kind", ["1-D", "2-D"])
def test_a_nondimensional_result_says_so_in_units_cf_tools_accept(kind: str,
                                                                  tmp_path: Path) -> None:
    ndim = 2 if kind == "2-D" else 1
    ds = open_result(write(simulate(SCENARIOS[kind]()), tmp_path / "r.nc"))
    for name in ds.variables:
        text = ds[name].attrs["units"]
        assert text == "1" and cf_units.Unit(text).is_dimensionless()
        assert ureg.parse_units(text).dimensionless
        a, b = EXPECTED[str(name)][ndim - 1]
        want = " ".join(s if p == 1 else f"{s}{p}" for s, p in (("L", a), ("T", b)) if p)
        assert ds[name].attrs.get("scale", "") == want, name
    assert ds.attrs["length_scale"].startswith("L:") and ds.attrs["time_scale"].startswith("T:")
    # the standard name "time" needs units of time; the T axis is found all the same
    assert ds.cf.standard_names == {} and ds.cf.axes["T"] == ["time"]


@pytest.mark.parametrize("kind", ["1-D", "2-D"])
@pytest.mark.parametrize("suffix", [".nc", ".zarr"])
def test_cf_xarray_finds_the_axes_and_the_standard_names(kind: str, suffix: str,
                                                         tmp_path: Path) -> None:
    ds = open_result(write(simulate(SCENARIOS[kind](**UNITS)), tmp_path / f"r{suffix}"))
    axes = ds.cf.axes
    assert axes["X"] == ["x"] and axes["T"] == ["time"]
    assert ("Y" in axes) == (kind == "2-D")
    if kind == "2-D":
        assert axes["Y"] == ["y"]
    assert ds.cf.standard_names == {"time": ["time"]}
    assert ds.cf["T"].name == "time"
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["title"] == "scenario" and "grainflow" in ds.attrs["source"]
    assert "simulate('scenario')" in ds.attrs["history"]


def test_accepted_unit_names_are_the_units_cf_units_knows() -> None:
    for table, dim in ((LENGTH_UNITS, "m"), (TIME_UNITS, "s")):
        for symbol, names in table.items():
            for text in (symbol, *names):
                assert cf_units.Unit(text).is_convertible(dim), text
                assert cf_units.Unit(text).convert(1.0, symbol) == pytest.approx(1.0), text
    for length in LENGTH_UNITS:
        for time in TIME_UNITS:
            _check_dimension(f"{length} {time}-1", (1, -1), length, time)
            _check_dimension(f"{length}3", (3, 0), length, time)


def test_unit_names_are_written_as_their_symbols() -> None:
    sc = make_scenario(units={"length": "metres", "time": "Minutes"})
    assert (sc.units.length, sc.units.time) == ("m", "min")
    assert 'length = "m"' in sc.to_toml()
    assert "[units]" not in make_scenario().to_toml()


@pytest.mark.parametrize(("units", "message"), [
    ({"length": "parsec", "time": "s"}, "[units] length = 'parsec' is not a length unit"),
    ({"length": "m", "time": "m"}, "[units] time = 'm' is not a time unit"),
    ({"length": "m"}, "[units]: give both length and time (missing time"),
    ({"time": "s"}, "[units]: give both length and time (missing length"),
    ({"length": 1.0, "time": "s"}, "[units] length must be a string"),
    ({"mass": "kg"}, "unknown key 'units.mass'"),
])
def test_bad_units_are_one_line(units: dict[str, Any], message: str) -> None:
    from grainflow.errors import ScenarioError

    with pytest.raises(ScenarioError) as err:
        make_scenario(units=units)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_table_and_the_walls_are_variables(tmp_path: Path) -> None:
    sc = _two_d()
    ds = open_result(write(simulate(sc), tmp_path / "r.nc"))
    grid = sc.grid
    np.testing.assert_array_equal(ds["table"].values, grid.active.astype(np.int8))
    np.testing.assert_array_equal(ds["walls"].values, grid.wall_mask.astype(np.int8))
    assert ds["walls"].values.any() and ds["table"].values.any()
    for name, meanings in (("table", "off_table on_table"), ("walls", "open wall")):
        assert ds[name].dims == ("y", "x") and ds[name].dtype == np.int8
        assert list(ds[name].attrs["flag_values"]) == [0, 1]
        assert ds[name].attrs["flag_meanings"] == meanings
    assert "table" not in simulate(make_scenario()).variables


def test_netcdf_is_compressed_by_frame_unless_asked_not_to(tmp_path: Path) -> None:
    import netCDF4

    ds = simulate(_two_d(grid={"n": [48, 36]}, **UNITS))
    packed, plain = write(ds, tmp_path / "z.nc"), write(ds, tmp_path / "p.nc", compress=False)
    with netCDF4.Dataset(packed) as nc:
        for name in ("u", "v"):
            assert nc[name].filters()["zlib"] and nc[name].filters()["complevel"] == 4
            assert nc[name].chunking() == [1, *ds["u"].shape[1:]]
        assert not nc["mass"].filters()["zlib"]  # a few numbers: not worth a chunk index
    with netCDF4.Dataset(plain) as nc:
        assert not nc["u"].filters()["zlib"] and nc["u"].chunking() == "contiguous"
    assert packed.stat().st_size < 0.7 * plain.stat().st_size
    again = write(open_result(packed), tmp_path / "again.nc", compress=False)
    with netCDF4.Dataset(again) as nc:  # not the encoding it was read with
        assert not nc["u"].filters()["zlib"]
    a, b = open_result(packed), open_result(plain)
    for name in ds.variables:
        np.testing.assert_array_equal(a[name].values, ds[name].values)
        np.testing.assert_array_equal(b[name].values, ds[name].values)
        assert str(a[name].attrs) == str(b[name].attrs)


def test_zarr_uses_its_default_compressor_unless_asked_not_to(tmp_path: Path) -> None:
    import zarr

    sc = _two_d()
    simulate(sc, out=tmp_path / "z.zarr")
    simulate(sc, out=tmp_path / "p.zarr", compress=False)
    packed = zarr.open_group(str(tmp_path / "z.zarr"), mode="r")["u"]
    plain = zarr.open_group(str(tmp_path / "p.zarr"), mode="r")["u"]
    assert len(packed.compressors) == 1 and plain.compressors == ()
    np.testing.assert_array_equal(packed[...], plain[...])


def test_the_command_line_writes_its_history_and_no_compress(tmp_path: Path,
                                                             monkeypatch) -> None:
    import netCDF4

    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.toml").write_text(make_scenario(**UNITS).to_toml())
    runner = CliRunner()
    for args in (["run", "p.toml", "-o", "a.nc", "-q"],
                 ["run", "p.toml", "-o", "b.nc", "-q", "--no-compress"]):
        monkeypatch.setattr("sys.argv", ["grainflow", *args])
        result = runner.invoke(main, args)
        assert result.exit_code == 0, result.output
    with netCDF4.Dataset(tmp_path / "a.nc") as a, netCDF4.Dataset(tmp_path / "b.nc") as b:
        assert a.history.endswith(": grainflow run p.toml -o a.nc -q")
        assert b.history.endswith("--no-compress")
        assert a["u"].filters()["zlib"] and not b["u"].filters()["zlib"]
        assert a.Conventions == "CF-1.10"


def test_a_writer_keeps_what_it_did_not_make(tmp_path: Path) -> None:
    """A coordinate reference variable and extra coordinate attributes survive a write."""
    ds = simulate(_two_d(**UNITS))
    ds["spatial_ref"] = ((), np.int64(0), {"crs_wkt": "LOCAL_CS[\"yard\"]"})
    ds["u"].attrs["grid_mapping"] = "spatial_ref"
    ds["x"].attrs["standard_name"] = "projection_x_coordinate"
    for suffix in (".nc", ".zarr"):
        back = open_result(write(ds, tmp_path / f"r{suffix}"))
        assert back["spatial_ref"].attrs["crs_wkt"] == "LOCAL_CS[\"yard\"]"
        assert back["u"].attrs["grid_mapping"] == "spatial_ref"
        assert back["x"].attrs["standard_name"] == "projection_x_coordinate"
        assert back["x"].attrs["axis"] == "X" and back["x"].attrs["units"] == "m"


def test_figure_labels_take_the_units_of_the_result(tmp_path: Path) -> None:
    dimensional = simulate(_two_d(**UNITS))
    assert label("x", dimensional) == "x [m]" and label("time", dimensional) == "time [s]"
    assert label("mass", dimensional) == "total mass [m³]"
    assert label("u", dimensional) == "standing layer u [m]"
    assert label("max_slope", dimensional) == "max one-sided slope of u"
    plain = open_result(write(simulate(make_scenario()), tmp_path / "r.nc"))
    assert label("x", plain) == "x [L]" and label("mass", plain) == "total mass [L²]"
    assert label("time", plain) == "time [T]"
    minutes = simulate(make_scenario(units={"length": "cm", "time": "min"}))
    assert label("time", minutes) == "time [min]" and label("mass", minutes).endswith("[cm²]")


def test_a_figure_of_a_dimensional_result_is_drawn(tmp_path: Path) -> None:
    from grainflow.many.workflows import result_figures

    for name, sc in (("one", make_scenario(**UNITS)), ("two", _two_d(**UNITS))):
        (path,) = result_figures([simulate(sc)], tmp_path / f"{name}.png", name)[:1]
        assert path.stat().st_size > 0


@pytest.mark.parametrize("command", ["run", "example", "demo", "compare", "sweep"])
def test_every_command_that_writes_results_has_no_compress(command: str) -> None:
    result = CliRunner().invoke(main, [command, "--help"])
    assert result.exit_code == 0 and "--no-compress" in result.output
