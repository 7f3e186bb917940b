"""The command line: runs, summaries, examples, and one clear line for bad input."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import xarray as xr
from click.testing import CliRunner

from conftest import PILE_TOML as PILE
from grainflow.cli import main


@pytest.fixture
def pile(tmp_path: Path) -> Path:
    path = tmp_path / "pile.toml"
    path.write_text(PILE)
    return path


def test_run_writes_a_result_with_the_public_layout(pile: Path, tmp_path: Path) -> None:
    out = tmp_path / "pile.nc"
    result = CliRunner().invoke(main, ["run", str(pile), "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    assert "properties: 5.1 ok, 5.2 ok, 5.3 ok, 5.4 ok" in result.output
    with xr.open_dataset(out) as ds:
        assert ds["u"].dims == ("time", "x") and ds["v"].dims == ("time", "x")
        for name in ("mass", "max_height", "max_slope", "inflow", "outflow"):
            assert ds[name].dims == ("time",)
        for attr in ("model", "alpha", "beta", "gamma", "dx", "steps", "rejected_steps",
                     "wall_seconds", "static", "grainflow_version"):
            assert attr in ds.attrs
        assert ds.attrs["model"] == "discrete"
        assert list(ds["time"].values) == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_model_option_and_set_override(pile: Path, tmp_path: Path) -> None:
    out = tmp_path / "pile2.nc"
    result = CliRunner().invoke(main, ["run", str(pile), "--model", "discrete-conservative",
                                       "--set", "model.beta=2", "--out", str(out), "-q"])
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as ds:
        assert ds.attrs["model"] == "discrete-conservative"
        assert ds.attrs["beta"] == 2.0


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('name = "discrete"', 'name = "discret"'), "did you mean 'discrete'"),
        (("n = 50", "n = 1"), "n must be an integer >= 2"),
        (("t_end = 1.0", "t_end = 0"), "t_end must be > 0"),
        (("0.8*minimum", "1.8*minimum"), "critical slope (4.4)"),
        (("0.8*minimum", "__import__('os').getcwd() + 0.8*minimum"), "__import__"),
        (("[grid]", "[grid]\nlenght = 1.0"), "did you mean 'length'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(pile: Path, tmp_path: Path, edit, message
                                                  ) -> None:
    pile.write_text(PILE.replace(*edit))
    out = tmp_path / "never.nc"
    result = CliRunner().invoke(main, ["run", str(pile), "--out", str(out), "-q"])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert message in lines[0]
    assert "Traceback" not in result.output
    assert not out.exists()
    assert not list(tmp_path.glob(".never.nc*"))


def test_missing_scenario_file(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["run", str(tmp_path / "nope.toml")])
    assert result.exit_code == 2 and "not found" in result.output


def test_example_list_and_run(tmp_path: Path) -> None:
    listing = CliRunner().invoke(main, ["example", "--list"])
    assert listing.exit_code == 0
    assert "pile" in listing.output and "conveyor" in listing.output
    result = CliRunner().invoke(main, ["example", "cavity-fill", "--out", str(tmp_path), "-q"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "cavity-fill-discrete-conservative.nc").exists()
    assert list(tmp_path.glob("cavity-fill*.png"))


def test_log_lines_when_not_a_terminal(pile: Path) -> None:
    result = CliRunner().invoke(main, ["run", str(pile)])
    assert result.exit_code == 0
    assert "discrete t=0.25 mass=" in result.stderr
    assert "properties:" in result.stdout


def test_demo_writes_results_and_a_figure(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["demo", "--out", str(tmp_path), "-q"])
    assert result.exit_code == 0, result.output
    for name in ("conveyor-discrete.nc", "conveyor-discrete-conservative.nc", "conveyor.png"):
        assert (tmp_path / name).stat().st_size > 0
    with xr.open_dataset(tmp_path / "conveyor-discrete-conservative.nc") as ds:
        assert abs(float(ds["ledger_error"].values[-1])) < 1e-12
        assert float(ds["inflow"].values[-1]) > 0


def _one_error_line(result) -> str:  # type: ignore[no-untyped-def]
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert "Traceback" not in result.output
    return lines[0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--plot", "{tmp}/p.txt", "-o", "{tmp}/x.nc"], "figures are written as .png, .pdf"),
        (["-o", "{tmp}/r.txt"], "results are written as .nc or .zarr"),
        (["-o", "/proc/x.nc"], "cannot write in the folder /proc"),
        (["-o", "{tmp}/a-file/x.nc"], "cannot write in the folder"),
        (["--plot", "{tmp}/a-file/p.png"], "cannot write in the folder"),
        (["--animate", "{tmp}/a.png"], "animations are written as .gif or .mp4"),
        (["--threads", "0"], "--threads 0: give a whole number >= 1"),
    ],
)
def test_bad_output_paths_are_refused_before_the_run(pile: Path, tmp_path: Path,
                                                     args: list[str], message: str) -> None:
    (tmp_path / "a-file").write_text("not a folder")
    before = sorted(tmp_path.iterdir())
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    result = CliRunner().invoke(main, ["run", str(pile), "-q", *args])
    assert result.exit_code == 2
    assert message in _one_error_line(result)
    assert sorted(tmp_path.iterdir()) == before  # nothing ran, nothing was written


def test_output_folders_are_created_when_written(pile: Path, tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "x.zarr"
    result = CliRunner().invoke(main, ["run", str(pile), "-q", "-o", str(out),
                                       "--plot", str(tmp_path / "figs" / "p.svg")])
    assert result.exit_code == 0, result.output
    assert out.is_dir() and (tmp_path / "figs" / "p.svg").stat().st_size > 0


def test_a_write_failure_is_one_line(pile: Path, tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import grainflow.cli as cli

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device", str(tmp_path / "p.png"))

    monkeypatch.setattr(cli, "write_figure", full_disk)
    result = CliRunner().invoke(main, ["run", str(pile), "-q", "--plot", str(tmp_path / "p.png")])
    assert result.exit_code == 1
    assert "No space left on device" in _one_error_line(result)


@pytest.mark.parametrize("command", [["demo"], ["example", "cavity-fill"],
                                     ["compare", "cavity-fill", "-m", "hk,discrete"]])
def test_commands_writing_folders_refuse_one_they_cannot_write(tmp_path: Path,
                                                               command: list[str]) -> None:
    (tmp_path / "a-file").write_text("")
    result = CliRunner().invoke(main, [*command, "-q", "--out", str(tmp_path / "a-file" / "o")])
    assert result.exit_code == 2
    assert "cannot write in the folder" in _one_error_line(result)


def test_plot_refuses_a_missing_result_and_a_bad_figure_name(pile: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["plot", str(tmp_path / "nothere.nc")])
    assert result.exit_code == 2
    assert _one_error_line(result) == f"error: {tmp_path / 'nothere.nc'}: no such file or folder"
    out = tmp_path / "r.nc"
    assert CliRunner().invoke(main, ["run", str(pile), "-q", "-o", str(out)]).exit_code == 0
    result = CliRunner().invoke(main, ["plot", str(out), "--out", str(tmp_path / "r.txt")])
    assert result.exit_code == 2 and "figures are written as" in _one_error_line(result)
    assert not (tmp_path / "r.txt").exists()


def test_example_checks_every_model_before_running(tmp_path: Path) -> None:
    result = CliRunner().invoke(main, ["example", "geyser-ledge", "--model", "hk,nope",
                                       "--out", str(tmp_path / "o"), "-q"])
    assert result.exit_code == 2
    assert "--model: unknown model 'nope'" in _one_error_line(result)
    assert not (tmp_path / "o").exists()


def test_check_takes_set_and_model(pile: Path) -> None:
    result = CliRunner().invoke(main, ["check", str(pile), "--model", "hk",
                                       "--set", "grid.n=80"])
    assert result.exit_code == 0, result.output
    assert "model hk, n=80" in result.output
    result = CliRunner().invoke(main, ["check", str(pile), "--set", "model.beta=-1"])
    assert result.exit_code == 2 and "beta" in _one_error_line(result)


def test_resume_without_a_checkpoint_says_it_starts_a_new_run(pile: Path, tmp_path: Path) -> None:
    store = tmp_path / "run.zarr"
    result = CliRunner().invoke(main, ["run", str(pile), "-q", "-o", str(store), "--resume"])
    assert result.exit_code == 0, result.output
    assert f"no checkpoint in {store}: starting a new run" in result.stderr
    assert store.is_dir()
    again = CliRunner().invoke(main, ["run", str(pile), "-q", "-o", str(store), "--resume"])
    assert again.exit_code == 0, again.output
    assert "holds a finished run" in again.stderr and "nothing to resume" in again.stderr


def test_compiling_is_announced_only_when_it_takes_long() -> None:
    import time

    from grainflow.warmup import announcing

    said: list[str] = []
    with announcing(said.append, after=0.05):
        time.sleep(0.3)
    assert said[0] == "compiling kernels (once per machine) ..."
    assert said[1].startswith("compiled in ") and len(said) == 2
    quick: list[str] = []
    with announcing(quick.append, after=5.0):
        pass
    assert quick == []


def test_warm_up_compiles_the_check_beside_and_leaves_no_process(monkeypatch) -> None:
    import subprocess

    from grainflow import warmup

    started: list[subprocess.Popen[bytes]] = []
    real = subprocess.Popen

    def spy(*args: object, **kwargs: object) -> subprocess.Popen[bytes]:
        proc = real(*args, **kwargs)  # type: ignore[call-overload]
        started.append(proc)
        return proc

    monkeypatch.setattr(warmup.subprocess, "Popen", spy)
    monkeypatch.setattr("grainflow.threads.available_cores", lambda: 2)
    warmup.warm(warmup.tiny("discrete", 1), beside=0.0)  # 1-D: never a second process
    assert started == []
    warmup.warm(warmup.tiny("discrete-conservative", 2, "none", 8), beside=0.0)
    assert len(started) == 1
    assert started[0].args[1:3] == ["-m", "grainflow.warmup"]
    assert started[0].returncode is not None  # it finished, or was stopped, with the warm-up
    warmup.warm(warmup.tiny("discrete-conservative", 2, "none", 8), beside=None)
    assert len(started) == 1


def test_the_second_process_of_a_warm_up_compiles_the_check() -> None:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "grainflow.warmup", "discrete", "2", "fixed",
                           "16"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr


def test_the_second_process_compiles_the_check_then_the_frame_kernels(monkeypatch) -> None:
    """The warm-up's tiny run saves its one frame after its steps (the loop of the steps is
    compiled first), and the second process, which compiles the check, then makes the frame's
    diagnostics on the same grid with the same types of layers as a run."""
    import numpy as np

    from grainflow import diagnostics, warmup

    assert warmup.tiny("discrete-conservative", 2, "none", 16).run.save_times == (1.0,)
    seen: list[tuple[Any, np.ndarray, np.ndarray]] = []
    real = diagnostics.frame_diagnostics

    def spy(grid: Any, u: np.ndarray, v: np.ndarray) -> dict[str, float]:
        seen.append((grid, u, v))
        return real(grid, u, v)

    monkeypatch.setattr(diagnostics, "frame_diagnostics", spy)
    warmup.compile_check("discrete-conservative", 2, "fixed", 16)
    assert len(seen) == 1
    grid, u, v = seen[0]
    assert grid.shape == (9, 9)
    assert u.dtype == v.dtype == np.float64 and u.flags.c_contiguous and v.ndim == 2


def test_warm_up_runs_the_scenarios_model_on_a_tiny_table() -> None:
    from grainflow.scenarios import Scenario
    from grainflow.warmup import tiny, warm

    sc = tiny("discrete-conservative", 2, "timed", 16)
    assert sc.grid.shape == (9, 9) and sc.params.directions == 16
    assert sc.source().time_dependent and sc.run.max_steps == 2
    from grainflow.examples import example_path

    cone = Scenario.from_toml(example_path("cone"))
    assert warm(cone) >= 0.0


def test_the_program_prints_and_writes_everything_before_it_exits(pile: Path,
                                                                 tmp_path: Path) -> None:
    """``grainflow`` ends without tearing the interpreter down (:func:`grainflow.cli.entry`):
    its status, its output through a pipe and its result are those of an ordinary exit."""
    import subprocess
    import sys

    out = tmp_path / "pile.nc"
    done = subprocess.run([sys.executable, "-m", "grainflow.cli", "run", str(pile), "-q",
                           "-o", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("discrete: ") and lines[-1] == f"  wrote {out}"
    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] == 5 and ds.attrs["status"] == "completed"
    bad = subprocess.run([sys.executable, "-m", "grainflow.cli", "run", str(tmp_path / "no.toml")],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and bad.stdout == ""
    assert len(bad.stderr.splitlines()) == 1 and "no.toml" in bad.stderr


def test_the_program_exits_as_usual_while_a_thread_runs_or_with_a_message(monkeypatch) -> None:
    import threading

    import grainflow.cli as cli

    def message() -> None:
        raise SystemExit("a message")

    monkeypatch.setattr(cli, "main", message)
    with pytest.raises(SystemExit) as caught:
        cli.entry()
    assert caught.value.code == "a message"

    release = threading.Event()
    worker = threading.Thread(target=release.wait)
    monkeypatch.setattr(cli, "main", lambda: worker.start())
    try:
        with pytest.raises(SystemExit) as caught:
            cli.entry()
        assert caught.value.code == 0
    finally:
        release.set()
        worker.join()
