"""Parameter sweeps: runs as Dask tasks, an index with the varied keys as dimensions, resume."""

from __future__ import annotations

import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from grainflow.cli import main
from grainflow.diagnostics import summary
from grainflow.errors import ScenarioError, SimulationError
from grainflow.io import open_result
from grainflow.many.sweeps import INLINE, Sweep, run_many, run_sweep
from grainflow.run.simulation import simulate

BASE = """
[model]
name = "discrete"
[grid]
n = 30
[initial]
u = "0.8*minimum(x, 1 - x)"
v = "0.01*(x > 0.3)*(x < 0.7)"
[run]
t_end = 0.5
save_every = 0.25
"""


def _files(tmp_path: Path, vary: str, extra: str = "") -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "base.toml"\n{extra}\n[vary]\n{vary}\n')
    return path


def test_sweep_on_a_local_cluster_with_a_failing_member(tmp_path: Path) -> None:
    # alpha = 0.5 makes the base scenario invalid: its pile has slopes 0.8 > alpha (4.4)
    path = _files(tmp_path, '"model.beta" = [0.5, 2.0]\n"model.alpha" = [1.0, 0.5]')
    out = tmp_path / "out"
    index = run_sweep(path, out, workers=2)
    assert index["status"].dims == ("model.beta", "model.alpha")
    assert index["model.beta"].values.tolist() == [0.5, 2.0]
    status = index["status"].values
    assert (status[:, 0] == "completed").all()
    assert (status[:, 1] == "invalid").all()
    assert all("critical slope (4.4)" in e for e in index["error"].values[:, 1])
    assert np.isnan(index["mass_change"].values[:, 1]).all()
    sweep = Sweep.from_toml(path)
    for beta_i, beta in enumerate((0.5, 2.0)):
        direct = summary(simulate(sweep.base.with_overrides({"model.beta": beta})))
        for key in ("mass_change", "overshoot", "ledger_error", "steps"):
            assert index[key].values[beta_i, 0] == direct[key], key
        result = open_result(out / str(index["result"].values[beta_i, 0]))
        assert result.attrs["beta"] == beta
    on_disk = open_result(out / "sweep.nc")
    assert on_disk["status"].values.tolist() == status.tolist()


def test_an_interrupted_sweep_resumes(tmp_path: Path) -> None:
    path = _files(tmp_path, '"model.beta" = [0.5, 1.0, 2.0]')
    out = tmp_path / "out"
    first = run_sweep(path, out, scheduler=INLINE)
    assert (first["reused"].values == 0).all()
    (out / str(first["result"].values[1])).unlink()  # as if the sweep had stopped before it
    seen: list[tuple[float, bool]] = []
    again = run_sweep(path, out, scheduler=INLINE,
                      on_result=lambda m, row, d, n: seen.append((m.values["model.beta"],
                                                                  row["reused"])))
    assert sorted(seen) == [(0.5, True), (1.0, False), (2.0, True)]
    for key in ("mass_change", "overshoot", "steps", "static_time"):
        assert np.array_equal(first[key].values, again[key].values, equal_nan=True), key


def test_zarr_sweep_continues_an_interrupted_member_from_its_checkpoint(tmp_path: Path) -> None:
    path = _files(tmp_path, '"model.beta" = [0.5, 1.0]', extra='format = "zarr"')
    out = tmp_path / "out"
    first = run_sweep(path, out, scheduler=INLINE)
    assert (first["status"].values == "completed").all()
    store = out / str(first["result"].values[0])
    assert store.suffix == ".zarr" and store.is_dir()
    reference = open_result(store)
    member = Sweep.from_toml(path).members()[0]
    assert member.scenario is not None

    def ctrl_c(t: float, d: dict[str, float]) -> None:
        if t >= 0.25:
            signal.raise_signal(signal.SIGINT)

    shutil.rmtree(store)  # run the first member again and interrupt it half-way
    with pytest.raises(SimulationError, match="interrupted"):
        simulate(member.scenario, out=store, on_frame=ctrl_c)
    again = run_sweep(path, out, scheduler=INLINE)
    assert again["reused"].values.tolist() == [0, 1]
    resumed = open_result(store)
    assert resumed.attrs["resumed"] == 1
    for name in ("u", "v", "mass", "time"):
        assert np.array_equal(resumed[name].values, reference[name].values), name


def test_run_many_keeps_order_and_reports_errors(tmp_path: Path) -> None:
    sweep = Sweep.from_toml(_files(tmp_path, '"model.beta" = [1.0]'))
    scenarios = [sweep.base, None, sweep.base.with_overrides({"model.beta": 3.0})]
    rows = run_many(scenarios, scheduler=INLINE, keep=True, errors=["bad on purpose"])
    assert [r["status"] for r in rows] == ["completed", "invalid", "completed"]
    assert rows[1]["error"] == "bad on purpose"
    assert rows[2]["dataset"].attrs["beta"] == 3.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('base = "base.toml"\nvaru = 1\n[vary]\n"model.beta" = [1]', "unknown key 'varu'"),
        ('base = "base.toml"\n[vary]\n"model.bata" = [1]', "did you mean 'model.beta'"),
        ('base = "base.toml"\n[vary]\n"beta" = [1]', "is not a scenario key"),
        ('base = "base.toml"\n[vary]\n', "[vary] is missing or empty"),
        ('base = "base.toml"\n[vary]\n"model.beta" = 1', "non-empty list"),
        ('base = "base.toml"\n[vary]\n"model.beta" = [1, 1]', "given twice"),
        ('base = "base.toml"\n[vary]\n"model.beta" = [1, "a"]', "mixes numbers and strings"),
        ('[vary]\n"model.beta" = [1]', "'base' must name"),
        ('base = "nothere.toml"\n[vary]\n"model.beta" = [1]', "scenario file not found"),
        ('base = "base.toml"\n[set]\n"model.beta" = 2\n[vary]\n"model.beta" = [1]',
         "in both [vary] and [set]"),
    ],
)
def test_bad_sweep_files_are_one_clear_line(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=None) as info:
        Sweep.from_toml(path)
    assert message in str(info.value) and "\n" not in str(info.value)
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [f"error: {info.value}"]
    assert not (tmp_path / "o").exists()


def test_cli_sweep_writes_the_index_and_flags_failures(tmp_path: Path) -> None:
    path = _files(tmp_path, '"model.alpha" = [1.0, 0.5]', extra='[set]\n"run.t_end" = 0.25')
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out),
                                       "--scheduler", "inline"])
    assert result.exit_code == 1, result.output
    assert "2 runs: 1 completed, 1 invalid" in result.output
    index = open_result(out / "sweep.nc")
    assert index["t_final"].values[0] == 0.25  # [set] applies to every run
    assert len(list((out / "runs").glob("*.nc"))) == 1


@pytest.mark.parametrize("address", ["nonsense", "tcp://localhost", "foo://host:8786"])
def test_a_bad_scheduler_address_is_one_line_and_writes_nothing(tmp_path: Path,
                                                                address: str) -> None:
    path = _files(tmp_path, '"model.beta" = [1, 2]')
    out = tmp_path / "out"
    with pytest.raises(ScenarioError, match="cannot reach the Dask scheduler"):
        run_sweep(path, out, scheduler=address)
    assert not out.exists()
    result = CliRunner().invoke(main, ["sweep", str(path), "--scheduler", address,
                                       "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert result.output.count("\n") == 1 and result.output.startswith("error: cannot reach")
    assert not out.exists()


def test_cli_sweep_refuses_zero_workers_in_one_line(tmp_path: Path) -> None:
    path = _files(tmp_path, '"model.beta" = [1]')
    result = CliRunner().invoke(main, ["sweep", str(path), "--workers", "0",
                                       "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert result.output == "error: --workers 0: give a whole number >= 1\n"
    assert not (tmp_path / "out").exists()
