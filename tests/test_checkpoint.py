"""Zarr output, checkpoints and resume: an interrupted run ends exactly like one never stopped."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_scenario
from grainflow.errors import ScenarioError, SimulationError
from grainflow.io import ZarrWriter, open_result
from grainflow.run import checkpoint
from grainflow.run.simulation import checkpoint_path, simulate
from grainflow.run.stepping import RunState

VARIABLES = ("u", "v", "mass", "max_height", "max_slope", "inflow", "outflow", "ledger_error",
             "steps")

# A run that pours matter onto a pile (so it never becomes static) with a small largest step,
# so that it makes tens of thousands of steps: long enough to be killed in the middle.
LONG = """
[model]
name = "discrete-conservative"
[grid]
n = 40
[initial]
u = "0.5*minimum(x, 1 - x)"
v = "0.01*(x > 0.3)*(x < 0.7)"
[source]
f = "0.2*(x > 0.45)*(x < 0.55)"
[run]
t_end = 0.8
save_every = 0.1
dt = 1e-5
checkpoint_every = 0.1
"""


def _poured(**run: object) -> object:
    return make_scenario(
        model={"name": "discrete-conservative"},
        source={"f": "0.5*(x > 0.4)*(x < 0.6)"},
        run={"t_end": 0.5, "save_every": 0.1, "dt": 1e-3, **run},
    )


def _assert_same_run(a: object, b: object) -> None:
    assert np.array_equal(a["time"].values, b["time"].values)  # type: ignore[index]
    for name in VARIABLES:
        assert np.array_equal(a[name].values, b[name].values), name  # type: ignore[index]
    for key in ("steps", "rejected_steps", "status", "static_time"):
        x, y = a.attrs[key], b.attrs[key]  # type: ignore[attr-defined]
        assert x == y or (isinstance(x, float) and math.isnan(x) and math.isnan(y)), key


@settings(max_examples=20, deadline=None)
@given(stop_at=st.integers(min_value=1, max_value=480))
def test_stopping_at_any_step_and_continuing_from_the_checkpoint_changes_nothing(
    stop_at: int,
) -> None:
    import tempfile

    from grainflow.run.simulation import prepare
    from grainflow.run.stepping import evolve

    sc = _poured()
    source, grid = sc.source(), sc.grid  # type: ignore[attr-defined]

    def frames_of(into: list[tuple[float, np.ndarray, np.ndarray, int]]) -> object:
        return lambda s: into.append((s.t, s.u.copy(), s.v.copy(), s.steps))

    once: list[tuple[float, np.ndarray, np.ndarray, int]] = []
    twice: list[tuple[float, np.ndarray, np.ndarray, int]] = []
    with np.errstate(under="ignore"):
        model, state, control = prepare(sc)  # type: ignore[arg-type]
        end = evolve(model, state, source, grid, control, frames_of(once))
        control = dataclasses.replace(control, burst=1)  # should_stop between every two steps
        model, first, _ = prepare(sc)  # type: ignore[arg-type]
        stopped = evolve(model, first, source, grid, control, frames_of(twice),
                         should_stop=lambda s: s.steps >= stop_at)
        assert stopped.status == "stopped" and first.steps == stop_at
        with tempfile.TemporaryDirectory() as folder:
            ck = checkpoint.Checkpoint(state=first, scenario=sc.to_toml(),  # type: ignore
                                       model=sc.model, frames=len(twice),  # type: ignore
                                       mass0=0.0, wall_seconds=0.0)
            back = checkpoint.read(checkpoint.write(Path(folder) / "c.npz", ck)).state
        model, _, _ = prepare(sc)  # type: ignore[arg-type]  # a fresh model, as a resume has
        again = evolve(model, back, source, grid, control, frames_of(twice))
    assert (again.status, again.static_time) == (end.status, end.static_time)
    assert len(once) == len(twice)
    for a, b in zip(once, twice, strict=True):
        assert a[0] == b[0] and a[3] == b[3]
        assert np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2])
    assert (back.steps, back.rejected, back.inflow, back.outflow) == (
        state.steps, state.rejected, state.inflow, state.outflow)


def test_zarr_output_equals_in_memory_run(tmp_path: Path) -> None:
    sc = _poured()
    ref = simulate(sc)
    ds = simulate(sc, out=tmp_path / "run.zarr", checkpoint_every=0.005)
    _assert_same_run(ref, ds)
    assert not checkpoint_path(tmp_path / "run.zarr").exists()  # finished: nothing to resume
    assert open_result(tmp_path / "run.zarr").sizes["time"] == len(sc.run.save_times)


def test_checkpoint_round_trip_is_exact(tmp_path: Path, rng: np.random.Generator) -> None:
    state = RunState(t=0.3, u=rng.random(9), v=rng.random(9), max_bound=1.7, dt=1e-3 / 3,
                     steps=12, rejected=2, inflow=0.1 / 3, outflow=2.0 / 7, next_save=4)
    ck = checkpoint.Checkpoint(state=state, scenario="[model]\nname = \"discrete\"\n",
                               model="discrete", frames=4, mass0=0.25, wall_seconds=1.5)
    back = checkpoint.read(checkpoint.write(tmp_path / "c.npz", ck))
    for name in ("t", "max_bound", "dt", "steps", "rejected", "inflow", "outflow", "next_save"):
        assert getattr(back.state, name) == getattr(state, name), name
    assert np.array_equal(back.state.u, state.u) and np.array_equal(back.state.v, state.v)
    assert (back.scenario, back.model, back.frames, back.mass0) == (ck.scenario, "discrete", 4,
                                                                     0.25)
    assert list(tmp_path.iterdir()) == [tmp_path / "c.npz"]  # no temporary file left


def test_bad_checkpoint_is_one_clear_line(tmp_path: Path) -> None:
    bad = tmp_path / "c.npz"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ScenarioError, match=r"the checkpoint is corrupt \(it is not a \.npz "
                       r"archive\); start again without --resume"):
        checkpoint.read(bad)
    with pytest.raises(ScenarioError, match="no checkpoint"):
        checkpoint.read(tmp_path / "missing.npz")


def test_compare_scenarios_names_the_changed_keys() -> None:
    a = _poured().to_toml()  # type: ignore[attr-defined]
    assert checkpoint.compare_scenarios(a, a) == []
    b = _poured(checkpoint_every=5.0).to_toml()  # type: ignore[attr-defined]
    assert checkpoint.compare_scenarios(a, b) == []  # does not change the result
    b = _poured(fps=12, size=[400, 300]).to_toml()  # type: ignore[attr-defined]
    assert checkpoint.compare_scenarios(a, b) == []  # the animations' rate and size neither
    c = make_scenario(model={"name": "discrete-conservative", "beta": 2.0},
                      source={"f": "0.5*(x > 0.4)*(x < 0.6)"},
                      run={"t_end": 0.5, "save_every": 0.1, "dt": 1e-3}).to_toml()
    assert checkpoint.compare_scenarios(a, c) == ["model.beta"]


def test_ctrl_c_checkpoints_and_resume_matches(tmp_path: Path) -> None:
    sc = _poured()
    ref = simulate(sc)
    store = tmp_path / "run.zarr"

    def interrupt(t: float, d: dict[str, float]) -> None:
        if abs(t - 0.2) < 1e-9:
            signal.raise_signal(signal.SIGINT)  # as Ctrl-C does

    with pytest.raises(SimulationError, match="interrupted") as info:
        simulate(sc, out=store, on_frame=interrupt, history="first")
    saved = info.value.partial.sizes["time"]
    assert saved == 3  # frames t = 0, 0.1, 0.2: all kept
    ck = checkpoint.read(checkpoint_path(store))
    assert ck.frames == saved and 0.2 <= ck.state.t < 0.3
    assert open_result(store).attrs["status"].startswith("interrupted")
    with pytest.raises(ScenarioError, match="--resume"):
        simulate(sc, out=store)  # would throw the interrupted run away
    other = make_scenario(model={"name": "discrete-conservative", "gamma": 2.0},
                          source={"f": "0.5*(x > 0.4)*(x < 0.6)"},
                          run={"t_end": 0.5, "save_every": 0.1, "dt": 1e-3})
    with pytest.raises(ScenarioError, match=r"another run \(differs in model.gamma\)"):
        simulate(other, out=store, resume=True)
    done = simulate(sc, out=store, resume=True, history="second")
    _assert_same_run(ref, done)
    assert done.attrs["resumed"] == 1
    lines = done.attrs["history"].split("\n")  # CF: one line per command, the newest last
    assert [line.split(": ", 1)[1] for line in lines] == ["first", "second"]
    assert not checkpoint_path(store).exists()
    again = simulate(sc, out=store, resume=True)  # finished: returned as it is
    _assert_same_run(ref, again)


def test_resume_needs_a_zarr_output(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"resume needs a \.zarr output"):
        simulate(_poured(), out=tmp_path / "run.nc", resume=True)
    (tmp_path / "taken.zarr").mkdir()
    (tmp_path / "taken.zarr" / "notes.txt").write_text("mine")
    with pytest.raises(ScenarioError, match="not a Zarr store"):
        simulate(_poured(), out=tmp_path / "taken.zarr")
    assert (tmp_path / "taken.zarr" / "notes.txt").read_text() == "mine"


def test_zarr_writer_cuts_back_to_the_checkpoint(tmp_path: Path) -> None:
    sc = make_scenario()
    grid = sc.grid
    w = ZarrWriter(tmp_path / "w.zarr", grid, {"status": "running"})
    u, v = sc.initial_state()
    zero = dict.fromkeys(("mass", "max_height", "max_slope", "inflow", "outflow",
                          "ledger_error", "steps"), 0.0)
    for k in range(5):
        w.add(0.1 * k, u + k, v, {**zero, "steps": k})
    again = ZarrWriter(tmp_path / "w.zarr", grid, {"status": "running"}, frames=3)
    again.add(0.1 * 3, u + 3, v, {**zero, "steps": 3})
    ds = open_result(tmp_path / "w.zarr")
    assert np.array_equal(ds["time"].values, 0.1 * np.arange(4))
    assert np.array_equal(ds["steps"].values, np.arange(4))
    assert ds["u"].values[:, 10].tolist() == (u[10] + np.arange(4)).tolist()


def _wait_for_a_checkpoint_past_zero(proc: subprocess.Popen[bytes], ckpt: Path) -> None:
    """Wait until the running ``proc`` has checkpointed a state with t > 0: an event, not a
    time, so that a busy machine only makes the wait longer."""
    deadline = time.monotonic() + 300
    while True:
        assert proc.poll() is None, proc.stderr.read().decode()  # type: ignore[union-attr]
        assert time.monotonic() < deadline, "no checkpoint with t > 0 was written"
        if ckpt.exists():
            try:
                if checkpoint.read(ckpt).state.t > 0.0:
                    return
            except ScenarioError:  # replaced while it was read: read the next one
                pass
        time.sleep(0.02)


def test_sigkill_then_resume_gives_the_uninterrupted_arrays(tmp_path: Path) -> None:
    import xarray as xr

    from grainflow.scenarios import Scenario

    scenario_file = tmp_path / "long.toml"
    scenario_file.write_text(LONG)
    store = tmp_path / "long.zarr"
    ckpt = checkpoint_path(store)
    cmd = [sys.executable, "-m", "grainflow.cli", "run", str(scenario_file), "--out", str(store),
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_a_checkpoint_past_zero(proc, ckpt)
        live = xr.open_zarr(store)  # a reader opens the run while it goes on
        assert live.sizes["time"] >= 1 and live.attrs["status"] == "running"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    ck = checkpoint.read(ckpt)  # the kill left the run unfinished
    assert 0.0 < ck.state.t < 1.0
    killed = open_result(store)
    assert killed.sizes["time"] >= ck.frames  # frames saved after the checkpoint are there too
    sc = Scenario.from_toml(scenario_file)
    resumed = simulate(sc, out=store, resume=True)
    reference = simulate(sc)
    _assert_same_run(reference, resumed)
    times = resumed["time"].values  # no frame lost, none saved twice
    assert times.size == len(sc.run.save_times) and (np.diff(times) > 0).all()
    assert np.allclose(times, sc.run.save_times, rtol=0, atol=1e-9)
    assert resumed.attrs["wall_seconds"] > 0 and resumed.attrs["resumed"] == 1


def test_cli_run_zarr_and_resume(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from grainflow.cli import main

    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(_poured().to_toml())  # type: ignore[attr-defined]
    runner = CliRunner()
    bad = runner.invoke(main, ["run", str(scenario_file), "--out", str(tmp_path / "r.nc"),
                               "--resume"])
    assert bad.exit_code == 2
    assert bad.output.strip().splitlines() == [
        "error: --resume needs --out DIR.zarr (the store of the run to continue)"]
    store = tmp_path / "r.zarr"
    first = runner.invoke(main, ["run", str(scenario_file), "--out", str(store), "-q"])
    assert first.exit_code == 0, first.output
    assert f"wrote {store}" in first.output
    again = runner.invoke(main, ["run", str(scenario_file), "--out", str(store), "-q",
                                 "--resume"])
    assert again.exit_code == 0, again.output
    _assert_same_run(open_result(store), simulate(_poured()))


def test_sigterm_checkpoints_and_exits_with_143(tmp_path: Path) -> None:
    scenario_file = tmp_path / "long.toml"
    scenario_file.write_text(LONG)
    store = tmp_path / "long.zarr"
    cmd = [sys.executable, "-m", "grainflow.cli", "run", str(scenario_file), "--out", str(store),
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_a_checkpoint_past_zero(proc, checkpoint_path(store))
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM
    lines = err.decode().strip().splitlines()
    assert len(lines) == 1 and "interrupted by SIGTERM" in lines[0], lines
    ck = checkpoint.read(checkpoint_path(store))  # taken as the run stopped
    assert open_result(store).sizes["time"] == ck.frames >= 1
