"""Hostile input, full disks, corrupt checkpoints, two writers: one line each, nothing lost,
nothing written into the grid.

Every case runs the command line as a user would and checks the exit status (2 for bad input,
1 for a run that failed, 128 + the signal for an interrupted one), that stderr is one line
without a traceback, and what is on disk afterwards: for bad input, the folder exactly as it
was; for a failed run, what it had saved (``NAME.partial.nc`` or the store, with its status),
with an older result untouched.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import resource
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner, Result

from conftest import PILE_TOML as PILE
from grainflow import limits, locks
from grainflow.cli import main
from grainflow.io import open_result
from grainflow.many import cluster
from grainflow.run import checkpoint
from grainflow.run.simulation import checkpoint_path, simulate
from grainflow.scenarios import Scenario

#: A pile under a source: not static, so a run can be stopped half-way (at t = 0.2).
POURED = """
[model]
name = "discrete-conservative"
[grid]
n = 40
[initial]
u = "0.5*minimum(x, 1 - x)"
v = "0.01*(x > 0.3)*(x < 0.7)"
[source]
f = "0.5*(x > 0.4)*(x < 0.6)"
[run]
t_end = 0.5
save_every = 0.1
dt = 1e-3
"""

#: Long enough to be signalled in the middle (tens of thousands of steps).
LONG = POURED.replace("dt = 1e-3", "dt = 2e-6").replace("t_end = 0.5", "t_end = 0.4")


# building the cases ------------------------------------------------------------------------
def snapshot(folder: Path) -> dict[str, tuple[str, str]]:
    """Every entry under ``folder`` (hidden ones too) with its kind and content digest."""
    out: dict[str, tuple[str, str]] = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            out[rel] = ("link", os.readlink(path))
        elif path.is_dir():
            out[rel] = ("dir", "")
        elif path.is_file():
            out[rel] = ("file", hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            out[rel] = ("special", "")
    return out


def one_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def invoke(args: list[str]) -> Result:
    result = CliRunner().invoke(main, args)
    # an exception the command let through would be caught by the runner, not printed
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        result.exception)
    return result


def write(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def pile(tmp: Path, *edits: str, name: str = "pile.toml", base: str = PILE) -> Path:
    """The scenario with each ``old -> new`` of ``edits`` (pairs) applied."""
    text = base
    for old, new in zip(edits[::2], edits[1::2], strict=True):
        assert old in text, old
        text = text.replace(old, new)
    return write(tmp, name, text)


def initial(tmp: Path, u: str) -> Path:
    return pile(tmp, 'u = "0.8*minimum(x, 1 - x)"', f"u = {u}")


def source(tmp: Path, f: str, base: str = PILE) -> Path:
    return pile(tmp, "[run]", f"[source]\nf = {f}\n[run]", base=base)


def png(path: Path, width: int, height: int) -> None:
    """A white 1-bit grayscale PNG of the given size (small on disk: it compresses well)."""
    row = b"\x00" + b"\xff" * ((width + 7) // 8)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    header = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                     + chunk(b"IDAT", zlib.compress(row * height, 1)) + chunk(b"IEND", b""))


def table_2d(tmp: Path, table: str, n: str = "[20, 20]") -> Path:
    return write(tmp, "table.toml", f"""
[model]
name = "discrete"
[grid]
length = [1.0, 1.0]
n = {n}
table = {table}
[initial]
u = "0"
v = "0"
[run]
t_end = 0.1
""")


def interrupted_store(tmp: Path) -> tuple[Path, Path]:
    """A Zarr store of a run stopped by Ctrl-C at t = 0.2, with its checkpoint."""
    scenario_file = write(tmp, "poured.toml", POURED)
    store = tmp / "run.zarr"

    def ctrl_c(t: float, d: dict[str, float]) -> None:
        if t >= 0.2 - 1e-9:
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(Exception, match="interrupted"):
        simulate(Scenario.from_toml(scenario_file), out=store, on_frame=ctrl_c)
    assert checkpoint_path(store).exists()
    return scenario_file, store


def with_checkpoint(tmp: Path, damage: Callable[[bytes], bytes]) -> list[str]:
    scenario_file, store = interrupted_store(tmp)
    ck = checkpoint_path(store)
    ck.write_bytes(damage(ck.read_bytes()))
    return ["run", str(scenario_file), "-q", "-o", str(store), "--resume"]


def nan_time(data: bytes) -> bytes:
    """The checkpoint ``data`` with its time replaced by NaN (written as grainflow writes)."""
    path = _TMP[0] / "nan.npz"
    path.write_bytes(data)
    ck = checkpoint.read(path)
    checkpoint.write(path, dataclasses.replace(ck, state=dataclasses.replace(ck.state,
                                                                             t=float("nan"))))
    out = path.read_bytes()
    path.unlink()
    return out


#: The folder of the test being set up (for the setup functions that need one).
_TMP: list[Path] = []


def flip(data: bytes) -> bytes:
    b = bytearray(data)
    for i in range(len(b) // 3, len(b) // 3 + 16):
        b[i] ^= 0xFF
    return bytes(b)


def fake_memory(gib: float) -> limits.Memory:
    free = int(gib * 2**30)
    return limits.Memory(free, f"this machine has {gib:g} GiB")


# bad input: exit status 2, one line, the folder untouched ------------------------------------
def _run(path: Path, *extra: str) -> list[str]:
    return ["run", str(path), "-q", "-o", str(path.parent / "out.nc"), *extra]


CASES: dict[str, tuple[Callable[[Path], list[str]], str]] = {
    # the kinds of bad value the README lists
    "negative layer": (lambda t: _run(initial(t, '"-0.1*minimum(x, 1 - x)"')), "u is negative"),
    "slope above alpha": (lambda t: _run(initial(t, '"1.8*minimum(x, 1 - x)"')),
                          "critical slope (4.4)"),
    "NaN in an array file": (lambda t: (np.save(t / "u.npy", np.full(51, np.nan)),
                                        _run(initial(t, '"u.npy"')))[1], "u is not finite"),
    "alpha = 0": (lambda t: _run(pile(t, 'name = "discrete"', 'name = "discrete"\nalpha = 0')),
                  "alpha must be a number > 0"),
    "gamma < 0": (lambda t: _run(pile(t, 'name = "discrete"', 'name = "discrete"\ngamma = -1')),
                  "gamma must be a number > 0"),
    "beta < 0": (lambda t: _run(pile(t, 'name = "discrete"', 'name = "discrete"\nbeta = -1')),
                 "beta must be a number >= 0"),
    "n < 2": (lambda t: _run(pile(t, "n = 50", "n = 1")), "n must be an integer >= 2"),
    "t_end <= 0": (lambda t: _run(pile(t, "t_end = 1.0", "t_end = 0")), "t_end must be > 0"),
    "unknown model": (lambda t: _run(pile(t, '"discrete"', '"discret"')),
                      "did you mean 'discrete'"),
    "unknown key": (lambda t: _run(pile(t, "[grid]", "[grid]\nlenght = 1")),
                    "did you mean 'length'"),
    "array of the wrong length": (lambda t: (np.save(t / "u.npy", np.zeros(50)),
                                             _run(initial(t, '"u.npy"')))[1],
                                  "the grid needs (51,)"),
    # expressions that try to run code
    "__import__": (lambda t: _run(initial(t, "\"__import__('os').getcwd()\"")), "__import__"),
    "attribute": (lambda t: _run(initial(t, '"x.__class__"')), "Attribute"),
    "lambda": (lambda t: _run(initial(t, '"(lambda: x)()"')), "'lambda: x' is not an allowed"),
    "comprehension": (lambda t: _run(initial(t, '"[i for i in x]"')), "ListComp"),
    "f-string": (lambda t: _run(initial(t, "\"f'{x}'\"")), "JoinedStr"),
    "subscript": (lambda t: _run(initial(t, '"x[0]"')), "Subscript"),
    "9**9**9": (lambda t: _run(initial(t, '"9**9**9*x"')), "failed"),
    # 1. functions that would write into the grid
    "sqrt(x, x)": (lambda t: _run(initial(t, '"0*sqrt(x, x)"')), "sqrt() takes 1 argument"),
    "abs(x + 1, x)": (lambda t: _run(initial(t, '"0*abs(x + 1, x)"')),
                      "abs() takes 1 argument"),
    "out=": (lambda t: _run(initial(t, '"0*sqrt(x, out=x)"')), "keyword argument"),
    "where=": (lambda t: _run(initial(t, '"0*sqrt(x, where=x > 0)"')), "keyword argument"),
    "dtype=": (lambda t: _run(initial(t, '"0*sqrt(x, dtype=1)"')), "keyword argument"),
    "clip with an output": (lambda t: _run(initial(t, '"0*clip(x, 0, 1, x)"')),
                            "clip() takes 3 arguments"),
    "a source writing x": (lambda t: _run(source(t, '"0*exp(x, x)"')), "exp() takes 1"),
    "a table writing x": (lambda t: _run(table_2d(t, '"hypot(x, y, x) >= 0"')),
                          "hypot() takes 2 arguments"),
    # 2. sizes, known before anything is allocated
    "n = 10**30": (lambda t: _run(pile(t, "n = 50", "n = " + "1" + "0" * 30)),
                   "n = 10**30 needs 6.94e+12 EiB per layer"),
    "n = 10**9": (lambda t: _run(pile(t, "n = 50", "n = 1000000000")),
                  "n = 10**9 needs 7.5 GiB per layer, 119 GiB for a run (16 layers); this "
                  "machine has 23 GiB"),
    "n = [100000, 100000]": (lambda t: _run(table_2d(t, '"1"', "[100000, 100000]")),
                             "n = [100000, 100000] needs 75 GiB per layer"),
    "n = 10**8 under a limit": (lambda t: _run(pile(t, "n = 50", "n = 100000000")),
                                "n = 10**8 needs 763 MiB per layer"),
    "frames kept in memory": (lambda t: _run(pile(t, "n = 50", "n = 5000000", "save_every = 0.25",
                                                  "save_every = 0.002")),
                              "501 saved frames kept in memory until the end (a .zarr output "
                              "streams them)"),
    ".npy claiming 10**11 values": (
        lambda t: (_npy_header(t / "u.npy", (10**11,)), _run(initial(t, '"u.npy"')))[1],
        "holds 100000000000 values of shape (100000000000,), the grid needs (51,)"),
    ".npy truncated": (lambda t: (_npy_header(t / "u.npy", (51,)), _run(initial(t, '"u.npy"')))[1],
                       "is truncated: its header declares 51 values"),
    "30000 x 30000 PNG": (lambda t: (png(t / "big.png", 30000, 30000),
                                     _run(table_2d(t, '"big.png"')))[1],
                          "is a 30000 x 30000 image (900000000 pixels); a mask may have at most"),
    "not a PNG": (lambda t: ((t / "m.png").write_bytes(b"GIF89a" * 10),
                             _run(table_2d(t, '"m.png"')))[1], "is not a PNG image"),
    "not a GeoTIFF": (lambda t: ((t / "m.tif").write_bytes(b"GIF89a" * 10),
                                 _run(table_2d(t, '"m.tif"')))[1], "is not a GeoTIFF"),
    ".asc declaring 10**10 cells": (
        lambda t: ((t / "m.asc").write_text(_ASC.format(cols=100000, rows=100000, dx="cellsize 1")
                                            + "1 1\n"), _run(table_2d(t, '"m.asc"')))[1],
        "is a raster of 100000 x 100000 cells; a raster input may have at most 67108864"),
    "a raster of the wrong shape": (
        lambda t: ((t / "m.asc").write_text(_ASC.format(cols=5, rows=4, dx="cellsize 1")
                                            + "1 1 1 1 1\n" * 4), _run(table_2d(t, '"m.asc"')))[1],
        "is a raster of 5 x 4 cells of 1, the grid needs 21 x 21"),
    "a raster of cells not square": (
        lambda t: ((t / "m.asc").write_text(_ASC.format(cols=21, rows=21, dx="dx 1\ndy 2")
                                            + "1 " * 441), _run(table_2d(t, '"m.asc"')))[1],
        "has cells that are not square (1 along x, 2 along y)"),
    # expressions: limits, and real values only
    "2000 characters of - - -": (lambda t: _run(initial(t, '"' + "- " * 999 + 'x"')),
                                 "nested more than 100 levels deep"),
    "a 998-term sum": (lambda t: _run(initial(t, '"0*(' + "+".join(["x"] * 998) + ')"')),
                       "nested more than 100 levels deep"),
    "2001 characters": (lambda t: _run(initial(t, '"0*x' + " " * 1998 + '"')),
                        "2001 characters, longer than the limit of 2000"),
    "(-1)**0.5": (lambda t: _run(initial(t, '"0.8*minimum(x, 1 - x) + 0*(-1)**0.5"')),
                  "gives a complex number"),
    "1e999": (lambda t: _run(initial(t, '"1e999*x"')), "larger than a float can hold"),
    # arrays that are not real numbers
    ".npy of strings": (lambda t: (np.save(t / "u.npy", np.array(["0"] * 51)),
                                   _run(initial(t, '"u.npy"')))[1], "holds strings"),
    ".npy of records": (lambda t: (np.save(t / "u.npy", np.zeros(51, "f8,i4")),
                                   _run(initial(t, '"u.npy"')))[1], "holds records"),
    ".npy of complex values": (lambda t: (np.save(t / "u.npy", np.zeros(51, complex)),
                                          _run(initial(t, '"u.npy"')))[1],
                               "holds complex numbers"),
    "empty .npy": (lambda t: ((t / "u.npy").write_bytes(b""), _run(initial(t, '"u.npy"')))[1],
                   "is not a .npy array (an empty file)"),
    ".nc of strings": (lambda t: (xr.Dataset({"u": ("x", np.array(["a"] * 51))}).to_netcdf(
        t / "u.nc"), _run(initial(t, '"u.nc"')))[1], "variable 'u' of"),
    "garbage .nc": (lambda t: ((t / "u.nc").write_bytes(b"garbage" * 99),
                               _run(initial(t, '"u.nc"')))[1], "is not a netCDF file"),
    "empty .nc": (lambda t: ((t / "u.nc").write_bytes(b""), _run(initial(t, '"u.nc"')))[1],
                  "is not a netCDF file (an empty file)"),
    # files that are not regular files, or too large
    "a folder as .npy": (lambda t: ((t / "u.npy").mkdir(), _run(initial(t, '"u.npy"')))[1],
                         "is a folder, not a regular file"),
    "a device as scenario": (lambda t: ["run", "/dev/zero", "-q"],
                             "error: /dev/zero: a character device, not a regular file"),
    "a 2 MiB scenario": (lambda t: ["run", str(write(t, "big.toml", "#" * (2 << 20))), "-q"],
                         "big.toml: 2 MiB, more than the 1 MiB a scenario file may be"),
    "a scenario not UTF-8": (lambda t: ["run", str(_bytes(t / "bad.toml", b"\xff\xfe")), "-q"],
                             "not UTF-8 text"),
    # 3. values that used to hang or be accepted
    "save_at with nan": (lambda t: _run(pile(t, "save_every = 0.25", "save_at = [0, nan, 1]")),
                         "save_at must hold finite numbers, got nan at position 1"),
    "save_at = [nan]": (lambda t: _run(pile(t, "save_every = 0.25", "save_at = [nan]")),
                        "save_at must hold finite numbers"),
    "save_at = [inf]": (lambda t: _run(pile(t, "save_every = 0.25", "save_at = [inf]")),
                        "save_at must hold finite numbers"),
    "dt below the round-off of t_end": (lambda t: _run(pile(t, "t_end = 1.0",
                                                           "t_end = 1.0\ndt = 1e-320")),
                                        "is below the round-off of t_end=1"),
    "TOML nested too deeply": (lambda t: ["run", str(write(t, "deep.toml", "a = " + "[" * 50000
                                                          + "]" * 50000)), "-q"],
                               "invalid TOML (arrays or tables nested too deeply to read)"),
    "a --set value nested too deeply": (lambda t: _run(pile(t), "--set",
                                                       "model.beta=" + "[" * 50000),
                                        "beta must be a number, got '[[[["),
    "a source overflowing": (lambda t: _run(source(t, '"1e307"')),
                             "f pours more matter per unit time than a float can hold"),
    "initial layers overflowing": (lambda t: _run(pile(t, 'v = "0.01*', 'v = "1e308*')),
                                   "u + v hold more matter than a float can hold"),
    # checkpoints
    "truncated checkpoint": (lambda t: with_checkpoint(t, lambda b: b[: len(b) // 2]),
                             "the checkpoint is corrupt (cannot read it: File is not a zip file)"
                             "; start again without --resume"),
    "checkpoint with flipped bytes": (lambda t: with_checkpoint(t, flip),
                                      "the checkpoint is corrupt"),
    "checkpoint that is not an archive": (lambda t: with_checkpoint(t, lambda b: b"x" * 99),
                                          "it is not a .npz archive); start again without"),
    "checkpoint with NaN time": (lambda t: with_checkpoint(t, nan_time),
                                 "(t = nan is not a finite number >= 0); start again without "
                                 "--resume"),
    "checkpoint of another scenario": (
        lambda t: [*with_checkpoint(t, lambda b: b)[:-1], "--set", "model.gamma=2", "--resume"],
        "the checkpoint is of another run (differs in model.gamma)"),
    # existing results
    "a finished .nc without --overwrite": (lambda t: _existing(t, "r.nc"),
                                           "already holds a result; pass --overwrite"),
    "a finished .zarr without --overwrite": (lambda t: _existing(t, "r.zarr"),
                                             "already holds a result; pass --overwrite"),
    "an interrupted .zarr without --resume": (
        lambda t: [a for a in with_checkpoint(t, lambda b: b) if a != "--resume"],
        "holds an interrupted run; resume it (--resume) or start again with --overwrite"),
    "a folder where the .nc goes": (lambda t: ((t / "r.nc").mkdir(),
                                               [*_run(pile(t))[:-1], str(t / "r.nc")])[1],
                                    "exists and is not a result file"),
    "an unfinished .zarr without a checkpoint": (lambda t: _unfinished(t),
                                                 "holds a run that did not finish"),
    "an output another run writes": (lambda t: _held(t), "is being written by another run "
                                                         f"(pid {os.getpid()} on"),
    # commands that read results
    "plot a garbage .nc": (lambda t: ["plot", str(_bytes(t / "r.nc", b"x" * 64))],
                           "not a netCDF file"),
    "plot a folder": (lambda t: ((t / "r.zarr").mkdir(), ["plot", str(t / "r.zarr")])[1],
                      "a folder that is not a Zarr store"),
}


#: The header of an ESRI ASCII grid.
_ASC = "ncols {cols}\nnrows {rows}\nxllcorner 0\nyllcorner 0\n{dx}\n"


def _bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _npy_header(path: Path, shape: tuple[int, ...]) -> None:
    with path.open("wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": shape})
        fh.write(b"\0" * 64)


def _existing(tmp: Path, name: str) -> list[str]:
    scenario_file = pile(tmp)
    out = tmp / name
    assert invoke(["run", str(scenario_file), "-q", "-o", str(out)]).exit_code == 0
    return ["run", str(scenario_file), "-q", "-o", str(out), "--set", "model.beta=2"]


def _unfinished(tmp: Path) -> list[str]:
    args = with_checkpoint(tmp, lambda b: b)
    checkpoint_path(Path(args[4])).unlink()
    return args


_HELD: list[int] = []


def _held(tmp: Path) -> list[str]:
    """An output whose lock this process holds, as a run going on would."""
    import fcntl

    args = _existing(tmp, "r.zarr")
    fd = os.open(locks.lock_path(tmp / "r.zarr"), os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}, started now\n".encode())
    _HELD.append(fd)
    return [*args, "--overwrite"]


@pytest.fixture
def released() -> Iterator[None]:
    yield
    while _HELD:
        fd = _HELD.pop()
        os.close(fd)


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_input_is_one_line_and_leaves_the_folder_untouched(
    case: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, released: None
) -> None:
    memory = {"n = 10**8 under a limit": 3.5, "frames kept in memory": 23.0}.get(case, 23.0)
    monkeypatch.setattr(limits, "available", lambda: fake_memory(memory))
    _TMP[:] = [tmp_path]
    setup, message = CASES[case]
    args = setup(tmp_path)
    before = snapshot(tmp_path)
    result = invoke(args)
    assert result.exit_code == 2, result.output
    assert message in one_line(result.stderr)
    assert snapshot(tmp_path) == before


def test_a_fifo_is_refused_without_reading_it(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "u.npy")
    os.mkfifo(tmp_path / "s.toml")
    scenario_file = initial(tmp_path, '"u.npy"')
    before = snapshot(tmp_path)
    for target, message in ((scenario_file, "u.npy' is a FIFO (named pipe)"),
                            (tmp_path / "s.toml", "s.toml: a FIFO (named pipe), not a regular "
                                                  "file")):
        proc = subprocess.run([sys.executable, "-m", "grainflow.cli", "run", str(target), "-q"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2
        assert message in one_line(proc.stderr)
    assert snapshot(tmp_path) == before


def test_a_memory_limit_is_read_from_the_process(tmp_path: Path) -> None:
    scenario_file = pile(tmp_path, "n = 50", "n = 100000000")
    limit = 4 << 30

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "grainflow.cli", "check", str(scenario_file)],
                          capture_output=True, text=True, timeout=120, preexec_fn=cap)
    assert proc.returncode == 2
    line = one_line(proc.stderr)
    assert "n = 10**8 needs 763 MiB per layer, 12 GiB for a run" in line
    assert "(ulimit -v 4194304)" in line


def test_a_large_or_long_run_is_announced_before_it_starts(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from grainflow.errors import SimulationError

    monkeypatch.setattr(limits, "LARGE_NODES", 40)  # 51 nodes count as a large grid here
    scenario_file = pile(tmp_path, "t_end = 1.0", "t_end = 1.0\ndt = 1e-7")
    said: list[str] = []
    with limits.listen(said.append):
        sc = Scenario.from_toml(scenario_file)
        with pytest.raises(SimulationError, match="interrupted"):
            simulate(sc, on_progress=lambda s: (said.append("stepping"),
                                                signal.raise_signal(signal.SIGINT)))
    grid = f"{scenario_file} [grid] n = 50"
    assert said[0] == f"{grid}: 51 nodes, 408 bytes per layer; setting up the initial data takes " \
                      "a while"
    assert said[1].startswith(f"{grid}: 51 nodes, 408 bytes per layer; about 1e+07 steps of the "
                              "first step's size, roughly 8.5 minutes")
    assert said[2] == "stepping"


# a run that fails: exit status 1, one line, its frames kept with their status --------------
def _partial_status(path: Path) -> tuple[str, int]:
    ds = open_result(path)
    return str(ds.attrs["status"]), int(ds.sizes["time"])


@pytest.mark.parametrize("out", ["r.nc", "r.zarr"])
def test_a_source_that_turns_invalid_keeps_the_frames(tmp_path: Path, out: str) -> None:
    scenario_file = source(tmp_path, '"sqrt(0.5 - t)"')
    result = invoke(["run", str(scenario_file), "-q", "-o", str(tmp_path / out)])
    assert result.exit_code == 1
    line = one_line(result.stderr)
    assert "[source] f at t=0.5" in line and "invalid value encountered in sqrt" in line
    kept = tmp_path / ("r.partial.nc" if out == "r.nc" else out)
    assert f"3 saved frames kept in {kept}" in line
    status, frames = _partial_status(kept)
    assert status.startswith("failed: ") and frames == 3
    assert not (tmp_path / "r.nc").exists()  # r.nc only ever holds a complete run
    assert not list(tmp_path.glob(".*")) and not locks.lock_path(tmp_path / out).exists()


def test_a_failed_run_does_not_replace_a_good_result(tmp_path: Path) -> None:
    good = tmp_path / "r.nc"
    assert invoke(["run", str(pile(tmp_path)), "-q", "-o", str(good)]).exit_code == 0
    before = good.read_bytes()
    failing = source(tmp_path, '"0.01*sqrt(0.5 - t)"')
    result = invoke(["run", str(failing), "-q", "-o", str(good), "--overwrite"])
    assert result.exit_code == 1
    assert f"kept in {tmp_path / 'r.partial.nc'}" in one_line(result.stderr)
    assert good.read_bytes() == before
    status, frames = _partial_status(tmp_path / "r.partial.nc")
    assert status.startswith("failed: ") and frames == 3
    again = invoke(["run", str(pile(tmp_path)), "-q", "-o", str(good), "--overwrite"])
    assert again.exit_code == 0  # a complete result replaces it, and the old partial goes
    assert not (tmp_path / "r.partial.nc").exists()


def test_a_source_of_1e307_stops_instead_of_running_on(tmp_path: Path) -> None:
    scenario_file = source(tmp_path, '"1e307*(x > 0.4)*(x < 0.6)"')
    result = invoke(["run", str(scenario_file), "-q", "-o", str(tmp_path / "r.nc")])
    assert result.exit_code == 1
    line = one_line(result.stderr)
    assert "the stable step dt=" in line and "is below the round-off of t" in line
    assert "the largest rolling layer v=" in line and "(node " in line
    ds = open_result(tmp_path / "r.partial.nc")
    for name in ("mass", "inflow", "outflow", "ledger_error", "max_slope"):
        assert np.isfinite(ds[name].values).all(), name


def test_no_frame_with_a_non_finite_number_is_written(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from grainflow import diagnostics

    real = diagnostics.frame_diagnostics
    calls = [0]

    def overflowing(grid: object, u: np.ndarray, v: np.ndarray) -> dict[str, float]:
        calls[0] += u.size > 9  # not the frames of the warm-up on its tiny table
        d = real(grid, u, v)
        if calls[0] == 3:
            d["mass"] = float("inf")
        return d

    monkeypatch.setattr(diagnostics, "frame_diagnostics", overflowing)
    result = invoke(["run", str(pile(tmp_path)), "-q", "-o", str(tmp_path / "r.nc")])
    assert result.exit_code == 1
    assert "no valid frame at t=0.5: mass is not finite (value inf)" in one_line(result.stderr)
    ds = open_result(tmp_path / "r.partial.nc")
    assert ds.sizes["time"] == 2 and np.isfinite(ds["mass"].values).all()


def test_a_full_disk_is_one_line_and_leaves_no_file(tmp_path: Path) -> None:
    scenario_file = pile(tmp_path, "n = 50", "n = 20000", "t_end = 1.0", "t_end = 0.01",
                         "save_every = 0.25", "save_every = 0.0025")
    before = snapshot(tmp_path)
    size = 64 << 10

    def small_files() -> None:  # writes past 64 kB fail as on a full disk (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    for out in ("r.nc", "r.zarr"):
        proc = subprocess.run(
            [sys.executable, "-m", "grainflow.cli", "run", str(scenario_file), "-q", "-o",
             str(tmp_path / out)], capture_output=True, text=True, timeout=300,
            preexec_fn=small_files)
        assert proc.returncode == 1, proc.stderr
        line = one_line(proc.stderr)
        assert f"cannot write {tmp_path / out}" in line
        assert "disk full" in line or "File too large" in line
        assert snapshot(tmp_path) == before


# two writers, stale locks, litter ---------------------------------------------------------
def _start(args: list[str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "grainflow.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(proc: subprocess.Popen[bytes], ready: Callable[[], bool]) -> None:
    deadline = time.monotonic() + 300
    while not ready():
        assert proc.poll() is None, proc.stderr.read().decode()  # type: ignore[union-attr]
        assert time.monotonic() < deadline
        time.sleep(0.02)


def test_a_second_writer_is_refused_naming_the_first(tmp_path: Path) -> None:
    scenario_file = write(tmp_path, "long.toml", LONG)
    store = tmp_path / "run.zarr"
    first = _start(["run", str(scenario_file), "-q", "-o", str(store)])
    try:
        _wait_for(first, lambda: (store / "zarr.json").exists())
        before = snapshot(tmp_path)
        for extra in ([], ["--overwrite"], ["--resume"]):
            second = invoke(["run", str(scenario_file), "-q", "-o", str(store), *extra])
            assert second.exit_code == 2
            line = one_line(second.stderr)
            assert f"is being written by another run (pid {first.pid} on" in line
            assert "lock run.zarr.lock" in line
        assert {k for k in snapshot(tmp_path) if not k.startswith("run.zarr")} == {
            k for k in before if not k.startswith("run.zarr")}
    finally:
        os.killpg(first.pid, signal.SIGTERM)
        first.communicate(timeout=120)
    assert first.returncode == 128 + signal.SIGTERM
    ds = open_result(store)  # the first run's frames, whole: no NaN from a second writer
    assert np.isfinite(ds["mass"].values).all() and ds.attrs["status"].startswith("interrupted")


def test_a_stale_lock_of_a_killed_run_is_taken_over(tmp_path: Path) -> None:
    scenario_file = pile(tmp_path)
    out = tmp_path / "r.nc"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    locks.lock_path(out).write_text(f"pid {dead} on {socket.gethostname()}, started then\n")
    result = invoke(["run", str(scenario_file), "-q", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert out.exists() and not locks.lock_path(out).exists()


def test_a_killed_run_leaves_the_older_store_until_its_first_frame(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from grainflow.run import stepping

    monkeypatch.setattr(stepping, "BURST", 8)  # progress, and so the signal, within 8 steps
    scenario_file = write(tmp_path, "poured.toml", POURED)
    store = tmp_path / "run.zarr"
    assert invoke(["run", str(scenario_file), "-q", "-o", str(store)]).exit_code == 0
    before = snapshot(tmp_path)
    later = Scenario.from_toml(scenario_file).with_overrides(
        {"run.save_at": [0.3, 0.5], "model.beta": 2.0})

    def ctrl_c(state: object) -> None:
        signal.raise_signal(signal.SIGINT)  # before the first frame, at t = 0.3

    with pytest.raises(Exception, match="interrupted"):
        simulate(later, out=store, overwrite=True, on_progress=ctrl_c)
    assert snapshot(tmp_path) == before  # the older store, its attributes and frames as they were
    assert open_result(store).attrs["beta"] == 1.0


def test_a_resume_removes_what_a_killed_run_left(tmp_path: Path) -> None:
    scenario_file, store = interrupted_store(tmp_path)
    litter = [tmp_path / f".{store.name}.checkpoint.npz.a1b2c3.tmp",
              tmp_path / f".{store.name}.d4e5f6.tmp",
              store / "u" / "c" / "1" / ("0." + "0123456789abcdef" * 2 + ".partial")]
    for path in litter:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"half")
    result = invoke(["run", str(scenario_file), "-q", "-o", str(store), "--resume"])
    assert result.exit_code == 0, result.output
    assert not any(path.exists() for path in litter)
    reference = simulate(Scenario.from_toml(scenario_file))
    resumed = open_result(store)
    for name in ("u", "v", "mass", "time"):
        assert np.array_equal(resumed[name].values, reference[name].values), name


# sweeps -----------------------------------------------------------------------------------
def _sweep(tmp: Path, vary: str, base: str = PILE) -> Path:
    write(tmp, "base.toml", base)
    return write(tmp, "sweep.toml", f'base = "base.toml"\n[vary]\n{vary}\n')


def test_a_member_that_fails_in_any_way_is_a_row(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import grainflow.run.simulation

    deep = "- " * 999 + "x"
    path = _sweep(tmp_path, f'"initial.v" = ["0", "{deep}", "0.01*(x > 0.3)*(x < 0.7)", "0*x"]')
    real = grainflow.run.simulation.simulate

    def bug(scenario: Scenario, *args: object, **kwargs: object) -> object:
        if scenario.data["initial"]["v"] == "0*x":
            raise RecursionError("maximum recursion depth exceeded")
        return real(scenario, *args, **kwargs)

    monkeypatch.setattr(grainflow.run.simulation, "simulate", bug)
    out = tmp_path / "out"
    result = invoke(["sweep", str(path), "--out", str(out), "--scheduler", "inline", "-q"])
    assert result.exit_code == 1
    assert "2 of 4 runs did not finish" in one_line(result.stderr)
    index = open_result(out / "sweep.nc")
    assert index["status"].values.tolist() == ["static", "invalid", "completed", "error"]
    assert "nested more than 100 levels deep" in str(index["error"].values[1])
    assert str(index["error"].values[3]) == "RecursionError: maximum recursion depth exceeded"


class _Server:
    """A TCP service on the loopback that is not Dask: silent, or answering like a web server."""

    def __init__(self, answer: bytes) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen()
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.answer = answer
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.answer:
                conn.sendall(self.answer)

    def close(self) -> None:
        self.sock.close()
        for conn in self.conns:
            conn.close()


@pytest.mark.parametrize(("answer", "message"), [
    (b"", "is not a Dask scheduler: it sent nothing within 0.5 s"),
    (b"HTTP/1.0 400 Bad request\r\n\r\n", "is not a Dask scheduler: it answered b'HTTP/1.0'"),
])
def test_a_scheduler_that_is_not_dask_is_one_line(tmp_path: Path, answer: bytes, message: str,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cluster, "PROBE_SECONDS", 0.5)
    path = _sweep(tmp_path, '"model.beta" = [1.0, 2.0]')
    server = _Server(answer)
    try:
        before = snapshot(tmp_path)
        result = invoke(["sweep", str(path), "--scheduler", server.address,
                         "--out", str(tmp_path / "out")])
    finally:
        server.close()
    assert result.exit_code == 2
    assert message in one_line(result.stderr)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("where", ["inline", "local"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_sweep_exits_with_128_plus_the_signal(tmp_path: Path, where: str,
                                                             signum: int) -> None:
    path = _sweep(tmp_path, '"model.beta" = [1.0, 2.0]', base=LONG)
    out = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out), "-q"]
    args += ["--scheduler", "inline"] if where == "inline" else ["--workers", "1"]
    proc = _start(args)
    try:  # a run has started: its result is locked
        _wait_for(proc, lambda: any((out / "runs").glob("*.lock")))
    finally:
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)  # Ctrl-C at a terminal: the whole process group
        else:
            os.kill(proc.pid, signum)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum
    line = one_line(err.decode())
    assert f"sweep interrupted by {signal.Signals(signum).name}" in line
    assert "finished runs are kept in" in line
    index = open_result(out / "sweep.nc")
    assert set(index["status"].values.tolist()) <= {"interrupted", "not run", "error"}
    assert not list((out / "runs").glob("*.lock"))
