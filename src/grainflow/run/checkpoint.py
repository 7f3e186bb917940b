"""Checkpoints: the full state of a run, written atomically, so that the run can be resumed.

A checkpoint holds every field of :class:`grainflow.run.stepping.RunState` (the layers, the time,
the last accepted step, the cumulative inflow and outflow, the accepted and rejected step
counts and the index of the next saved time), what the output needs to continue (the number of
frames written, the mass of the first frame for the ledger, the wall time used so far) and the
scenario's TOML text, so that a resume can check that it continues the same run.

The stepper is deterministic and a checkpoint is taken between two steps (see the
``should_stop`` hook of :class:`grainflow.run.stepping.Stepper`), so a run resumed from a checkpoint
makes exactly the steps, and saves exactly the frames, of a run that was never interrupted.

The file is a NumPy ``.npz`` archive without pickled objects, written to a temporary file in
the same folder, flushed to disk and moved in place: a reader (or a resume after a crash) sees
the previous checkpoint or the new one, never a half-written one.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError, one_line
from grainflow.io import atomic_file
from grainflow.run.stepping import RunState

__all__ = ["FORMAT", "START_AGAIN", "Checkpoint", "compare_scenarios", "read", "write"]

#: Version of the checkpoint layout; a checkpoint of another version is refused.
FORMAT = 1

#: Scenario keys that may change between a run and its resume (they do not change the result).
RESUMABLE_CHANGES = frozenset({"run.checkpoint_every", "run.fps", "run.size", "title",
                               "description"})

_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(RunState))


@dataclass(frozen=True)
class Checkpoint:
    """A run's state between two steps, with what is needed to continue its output.

    Attributes
    ----------
    state
        The stepper state; resuming passes it to :func:`grainflow.stepping.evolve`.
    scenario
        TOML text of the scenario that was running (``Scenario.to_toml()``).
    model
        Name of the model that was running.
    frames
        Number of frames written to the output when the checkpoint was taken.
    mass0
        Mass of the first frame (the reference of the mass ledger), NaN before the first frame.
    wall_seconds
        Wall time the run had used.
    version
        grainflow version that wrote the checkpoint.
    """

    state: RunState
    scenario: str
    model: str
    frames: int
    mass0: float
    wall_seconds: float
    version: str = ""


def write(path: str | Path, checkpoint: Checkpoint) -> Path:
    """Write ``checkpoint`` to ``path`` atomically (temporary file, fsync, rename).

    Parameters
    ----------
    path
        The checkpoint file (conventionally ``checkpoint.npz`` inside the run's Zarr store).
    checkpoint
        What to write; the state's arrays are copied, so the run may continue at once.

    Returns
    -------
    Path
        ``path``.
    """
    from grainflow import __version__

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {
        "format": np.asarray(FORMAT),
        "scenario": np.asarray(checkpoint.scenario),
        "model": np.asarray(checkpoint.model),
        "frames": np.asarray(checkpoint.frames, dtype=np.int64),
        "mass0": np.asarray(checkpoint.mass0, dtype=np.float64),
        "wall_seconds": np.asarray(checkpoint.wall_seconds, dtype=np.float64),
        "version": np.asarray(checkpoint.version or __version__),
    }
    for name in _STATE_FIELDS:
        arrays[f"state.{name}"] = np.asarray(getattr(checkpoint.state, name))
    with atomic_file(path) as tmp, tmp.open("wb") as fh:
        np.savez(fh, allow_pickle=False, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    try:  # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return path
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)
    return path


def _scalar(value: np.ndarray) -> Any:
    return value.item() if value.ndim == 0 else value


#: The advice of every refusal of a checkpoint that cannot be resumed.
START_AGAIN = "start again without --resume (--overwrite replaces the store)"


def _corrupt(path: Path, what: str) -> ScenarioError:
    return ScenarioError(f"{path}: the checkpoint is corrupt ({what}); {START_AGAIN}")


def read(path: str | Path, max_bytes: int | None = None) -> Checkpoint:
    """Read a checkpoint written by :func:`write`, and check that it can be resumed.

    Parameters
    ----------
    path
        The checkpoint file; it must be a regular file.
    max_bytes
        Its largest plausible size (the resume knows it from the grid); a larger file is
        refused before it is read.

    Raises
    ------
    ScenarioError
        If the file is missing, unreadable, of another format version, incomplete or corrupt
        (an archive that does not open, a time, step or count that is not a finite number of
        the right sign, layers that are not finite), in one line saying which and that the
        run must start again without ``--resume``.
    """
    from grainflow.readers import open_regular

    path = Path(path)
    if not path.exists():
        raise ScenarioError(f"{path}: no checkpoint to resume from")
    with open_regular(path, str(path), max_bytes, "the checkpoint of this grid") as (fh, _n):
        if fh.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
            raise _corrupt(path, "it is not a .npz archive")
        fh.seek(0)
        try:
            with np.load(fh, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as exc:  # zipfile, zlib, NumPy: a damaged archive fails in many ways
            raise _corrupt(path, f"cannot read it: {one_line(exc, 120)}") from None
    if "format" not in arrays or arrays["format"].shape != () or int(arrays["format"]) != FORMAT:
        found = arrays["format"] if "format" in arrays else "none"
        raise ScenarioError(
            f"{path}: checkpoint format {found} is not the format {FORMAT} this grainflow "
            f"reads; {START_AGAIN}"
        )
    missing = [f"state.{n}" for n in _STATE_FIELDS if f"state.{n}" not in arrays]
    missing += [k for k in ("scenario", "model", "frames", "mass0", "wall_seconds")
                if k not in arrays]
    if missing:
        raise _corrupt(path, f"it lacks {', '.join(missing)}")
    try:
        checkpoint = _build(arrays)
    except (TypeError, ValueError, OverflowError) as exc:
        raise _corrupt(path, one_line(exc, 160)) from None
    problem = _problem(checkpoint)
    if problem:
        raise _corrupt(path, problem)
    return checkpoint


def _build(arrays: dict[str, np.ndarray]) -> Checkpoint:
    kwargs: dict[str, Any] = {}
    for name in _STATE_FIELDS:
        value = arrays[f"state.{name}"]
        if name in ("u", "v"):
            if value.ndim not in (1, 2) or value.dtype.kind != "f":
                raise ValueError(f"state.{name} is not a layer (shape {value.shape}, "
                                 f"dtype {value.dtype})")
            kwargs[name] = value.astype(np.float64)
        else:
            if value.ndim != 0 or value.dtype.kind not in "iuf":
                raise ValueError(f"state.{name} is not a number")
            kwargs[name] = value.item()
    for name in ("steps", "rejected", "next_save"):
        if kwargs[name] != int(kwargs[name]):
            raise ValueError(f"state.{name} = {kwargs[name]} is not a whole number")
        kwargs[name] = int(kwargs[name])
    for name in ("frames", "mass0", "wall_seconds"):
        if arrays[name].ndim != 0:
            raise ValueError(f"{name} is not a number")
    for name in ("scenario", "model"):
        if arrays[name].ndim != 0 or arrays[name].dtype.kind != "U":
            raise ValueError(f"{name} is not a text")
    return Checkpoint(
        state=RunState(**kwargs),
        scenario=str(arrays["scenario"]),
        model=str(arrays["model"]),
        frames=int(arrays["frames"]),
        mass0=float(arrays["mass0"]),
        wall_seconds=float(arrays["wall_seconds"]),
        version=str(arrays.get("version", "")),
    )


def _problem(ck: Checkpoint) -> str:
    """What makes a checkpoint impossible to resume from, or ``""``."""
    s = ck.state
    if s.u.shape != s.v.shape:
        return f"the layers have shapes {s.u.shape} and {s.v.shape}"
    for name in ("t", "max_bound", "inflow", "outflow"):
        value = getattr(s, name)
        if not math.isfinite(value) or value < 0:
            return f"{name} = {value} is not a finite number >= 0"
    if math.isnan(s.dt) and s.steps == 0:
        pass  # no step made yet
    elif not (math.isfinite(s.dt) and s.dt > 0):
        return f"the last step dt = {s.dt} is not a finite number > 0"
    for name in ("steps", "rejected", "next_save"):
        if getattr(s, name) < 0:
            return f"{name} = {getattr(s, name)} is negative"
    for name in ("u", "v"):
        bad = ~np.isfinite(getattr(s, name))
        if bad.any():
            return f"{name} is not finite at node {int(np.flatnonzero(bad)[0])}"
    if ck.frames < 0 or ck.frames != s.next_save:
        return f"it knows of {ck.frames} frames but of {s.next_save} saved times"
    if (ck.frames == 0) != math.isnan(ck.mass0) or math.isinf(ck.mass0):
        return f"the first frame's mass {ck.mass0} does not match {ck.frames} frames"
    if not (math.isfinite(ck.wall_seconds) and ck.wall_seconds >= 0):
        return f"wall_seconds = {ck.wall_seconds} is not a finite number >= 0"
    try:
        tomllib.loads(ck.scenario)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        return f"its scenario is not TOML: {one_line(exc, 80)}"
    return ""


def _flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def compare_scenarios(saved: str, current: str) -> list[str]:
    """Dotted keys whose values differ between two scenario TOML texts.

    Keys in :data:`RESUMABLE_CHANGES` are ignored; ``[]`` means the texts describe the same run.
    """
    a = _flatten(tomllib.loads(saved))
    b = _flatten(tomllib.loads(current))
    keys = sorted(set(a) | set(b))
    return [k for k in keys if k not in RESUMABLE_CHANGES and a.get(k) != b.get(k)]
