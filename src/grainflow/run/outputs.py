"""Where a run writes: existing results, one writer at a time, what killed runs left, resuming.

The rules every run with an output follows (:func:`grainflow.run.simulation.simulate`):

* an existing result (a ``.nc`` file, a ``.zarr`` store) is replaced only when asked
  (``overwrite=True``, the command line's ``--overwrite``); otherwise the run is refused in
  one line before it starts. A path that is not a result (a folder where a ``.nc`` goes, a
  folder that is not a Zarr store) is never replaced;
* one run writes an output at a time: :func:`claimed` holds its lock
  (:mod:`grainflow.locks`) for the whole run, and removes the temporary files a killed run
  left beside it and inside it (:func:`grainflow.io.remove_litter`);
* a resume continues from the store's checkpoint (:func:`checkpoint_path`), checked before
  the store is touched (:func:`resume_point`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from grainflow import locks
from grainflow.errors import ScenarioError
from grainflow.io import is_zarr, remove_litter
from grainflow.run import checkpoint
from grainflow.scenarios import Scenario

__all__ = [
    "FINISHED",
    "checkpoint_path",
    "claimed",
    "refuse_existing",
    "resume_point",
    "stored_history",
    "stored_resumes",
    "stored_status",
]

#: Statuses of a run that has ended (a store with one of them has nothing to resume).
FINISHED = ("completed", "static", "max_steps")

#: How to ask for an existing result to be replaced, in messages.
OVERWRITE = "pass --overwrite to replace it (overwrite=True in Python)"


def checkpoint_path(store: str | Path) -> Path:
    """The checkpoint file of a run written to the Zarr store ``store``: ``store.checkpoint.npz``.

    It sits beside the store (a Zarr reader lists every entry inside one) and exists only while
    the run is unfinished: it is removed when the run ends or fails.
    """
    store = Path(store)
    return store.with_name(store.name + ".checkpoint.npz")


def is_store(path: Path) -> bool:
    """Whether ``path`` is a Zarr store (a folder with its metadata)."""
    return path.is_dir() and ((path / "zarr.json").exists() or (path / ".zgroup").exists())


def stored_status(path: Path) -> str | None:
    """The ``status`` attribute of the Zarr store ``path``, or ``None`` if it cannot be read."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", use_consolidated=False)
        return str(group.attrs.get("status", ""))
    except Exception:  # not a readable store: treat as absent
        return None


def stored_history(path: Path) -> str:
    """The CF ``history`` attribute of the Zarr store ``path`` (``""`` if it has none)."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", use_consolidated=False)
        return str(group.attrs.get("history", ""))
    except Exception:
        return ""


def stored_resumes(path: Path) -> int:
    """How often the run in the Zarr store ``path`` was resumed (0 if unknown)."""
    import zarr

    try:
        group = zarr.open_group(str(path), mode="r", use_consolidated=False)
        return int(group.attrs.get("resumed", 0))  # type: ignore[arg-type]
    except Exception:
        return 0


def refuse_existing(path: Path, *, resume: bool, overwrite: bool, locked: bool = False) -> None:
    """Refuse, in one line, an output that holds something this run may not replace.

    A resume's store is checked by :func:`resume_point` instead. An output that another run
    writes is refused first, naming that run (``locked``: this process holds the lock).
    """
    if not locked:
        locks.check_free(path)
    if is_zarr(path):
        if path.exists() and not is_store(path):
            raise ScenarioError(f"{path} exists and is not a Zarr store; not replacing it")
        if resume or overwrite:
            return
        if checkpoint_path(path).exists():
            raise ScenarioError(f"{path} holds an interrupted run; resume it (--resume) or "
                                "start again with --overwrite")
        if path.exists():
            raise ScenarioError(f"{path} already holds a result; {OVERWRITE}")
        return
    if path.exists() or path.is_symlink():
        if not path.is_file():
            raise ScenarioError(f"{path} exists and is not a result file; not replacing it")
        if not overwrite:
            raise ScenarioError(f"{path} already holds a result; {OVERWRITE}")


@contextmanager
def claimed(path: Path) -> Iterator[None]:
    """Hold the lock of the output ``path`` for a block, after removing a killed run's litter.

    Raises
    ------
    ScenarioError
        If another run writes ``path`` (the message names it) or its folder cannot be made.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot make its folder ({exc.strerror})") from None
    with locks.hold(path):
        remove_litter(path)
        yield


def resume_point(path: Path, scenario: Scenario) -> checkpoint.Checkpoint | None:
    """The checkpoint of the store ``path`` to continue from, or ``None`` if it has none.

    Raises
    ------
    ScenarioError
        If the checkpoint is corrupt, of another scenario or of another grid (one line; a
        corrupt one says to start again without ``--resume``).
    """
    ckpt_path = checkpoint_path(path)
    if not ckpt_path.exists() and not ckpt_path.is_symlink():
        return None
    nodes = math.prod(scenario.grid.shape)
    plausible = 2 * 8 * nodes + 8 * len(scenario.to_toml()) + (1 << 20)
    ckpt = checkpoint.read(ckpt_path, max_bytes=plausible)
    changed = checkpoint.compare_scenarios(ckpt.scenario, scenario.to_toml())
    if changed:
        raise ScenarioError(
            f"{path}: cannot resume, the checkpoint is of another run "
            f"(differs in {', '.join(changed[:5])}{' ...' if len(changed) > 5 else ''})"
        )
    if ckpt.state.u.shape != scenario.grid.shape:
        raise ScenarioError(f"{path}: checkpoint layers have shape {ckpt.state.u.shape}, "
                            f"the grid needs {scenario.grid.shape}")
    run = scenario.run
    state = ckpt.state
    if state.t > run.t_end * (1 + 1e-12) or state.next_save > len(run.save_times):
        raise ScenarioError(
            f"{ckpt_path}: the checkpoint is corrupt (t = {state.t:.6g} with "
            f"{state.next_save} saved times, in a run to t_end = {run.t_end:g} with "
            f"{len(run.save_times)}); {checkpoint.START_AGAIN}"
        )
    if not is_store(path):
        raise ScenarioError(f"{path}: no Zarr store beside the checkpoint "
                            f"{ckpt_path.name}; {checkpoint.START_AGAIN}")
    return ckpt
