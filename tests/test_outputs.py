"""Output files: atomic, readable by others, paths and overrides as a user expects."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import make_scenario
from grainflow.cli import main
from grainflow.io import atomic_file


def test_atomic_file_leaves_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "out.nc"
    with pytest.raises(RuntimeError), atomic_file(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_written_files_follow_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "a.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(old)
    mode = stat.S_IMODE((tmp_path / "a.txt").stat().st_mode)
    assert mode == 0o644


def test_set_paths_are_relative_to_the_current_folder(tmp_path: Path, monkeypatch) -> None:
    x = np.linspace(0, 1, 51)
    np.save(tmp_path / "u.npy", 0.5 * np.minimum(x, 1 - x))
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(main, ["run", "pile", "--set", "grid.n=50", "--set",
                                       "initial.u=u.npy", "--set", "run.t_end=0.2", "-q"])
    assert result.exit_code == 0, result.output


def test_overriding_save_at_replaces_save_every() -> None:
    sc = make_scenario().with_overrides({"run.save_at": [0.0, 0.5, 1.0]})
    assert sc.run.save_times == (0.0, 0.5, 1.0)
    again = sc.with_overrides({"run.save_every": 0.5})
    assert again.run.save_times == (0.0, 0.5, 1.0)


def test_parameter_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "pile.toml"
    path.write_text('[model]\ngamma = -1\n[run]\nt_end = 1.0\n')
    result = CliRunner().invoke(main, ["check", str(path)])
    assert result.exit_code == 2
    assert str(path) in result.output and "gamma must be" in result.output
