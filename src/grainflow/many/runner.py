"""Many runs as Dask tasks: the machinery under the sweeps and the studies.

:func:`run_many` runs a list of scenarios, each as one Dask task that calls
:func:`grainflow.run.simulation.simulate` and writes its own result file
(:func:`run_member`), and returns one summary row per run (:data:`SUMMARY_FIELDS`). With no
scheduler the tasks go to a :class:`dask.distributed.LocalCluster` of worker processes on this
machine (:mod:`grainflow.many.cluster`); with an address (``tcp://host:8786``) to an existing
Dask cluster, whose workers must have grainflow installed and see the same file system; with
:data:`INLINE` they run one after another in this process, without Dask. A run whose result
file already exists and holds a finished run is not run again (its summary is read from the
file).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from grainflow.errors import ScenarioError, SimulationError, one_line
from grainflow.run.outputs import FINISHED
from grainflow.scenarios import Scenario

__all__ = ["INLINE", "SUMMARY_FIELDS", "run_many", "run_member", "summary_row"]

#: ``scheduler`` value that runs the tasks in this process, one after another, without Dask.
INLINE = "inline"

#: Per-run numbers of the index (``NaN`` where a run has no result), with their meaning.
SUMMARY_FIELDS: dict[str, str] = {
    "mass_change": "mass(t_end) - mass(0)",
    "static_time": "time from which the run was static (NaN if it never was)",
    "overshoot": "max over the run of max(u+v), minus its initial value",
    "max_slope": "largest one-sided slope of u over the run",
    "ledger_error": "largest |mass(t) - mass(0) - inflow(t) + outflow(t)|",
    "inflow": "matter poured in by the source",
    "outflow": "matter that left over the table's edge",
    "t_final": "time of the last saved frame",
    "steps": "accepted steps",
    "rejected_steps": "rejected (halved) steps",
    "wall_seconds": "wall time of the run",
}


def summary_row(ds: Any) -> dict[str, Any]:
    """The summary numbers of one result (:data:`SUMMARY_FIELDS`), its status and its error."""
    from grainflow.diagnostics import summary

    status = str(ds.attrs.get("status", ""))
    row: dict[str, Any] = {"status": status.split(":")[0], "error": ""}
    if ":" in status:
        row["error"] = status.partition(":")[2].strip()
    if ds.sizes.get("time", 0) == 0:
        return row
    s = summary(ds)
    row.update({k: float(s[k]) for k in ("mass_change", "static_time", "overshoot", "max_slope",
                                        "ledger_error", "inflow", "outflow", "wall_seconds")})
    row.update(t_final=float(s["t"]), steps=float(s["steps"]),
               rejected_steps=float(s["rejected_steps"]))
    return row


def run_member(scenario: Scenario, out: str | None = None, keep: bool = False,
               threads: int = 1, compress: bool = True,
               history: str | None = None) -> dict[str, Any]:
    """Run one scenario and summarise it: the body of every task of :func:`run_many`
    (``compress`` and ``history`` are :func:`~grainflow.run.simulation.simulate`'s).

    Never raises for a run that fails: the returned row has ``status`` ``"failed"``
    (:class:`~grainflow.errors.SimulationError`, with the frames saved before the failure
    written to ``out``), ``"invalid"`` (:class:`~grainflow.errors.ScenarioError`) or
    ``"error"`` (anything else), and ``error`` says why. A ``.zarr`` ``out`` holding an
    interrupted run with its checkpoint is resumed from it.
    """
    import dask

    from grainflow import threads as threads_mod
    from grainflow.io import is_zarr
    from grainflow.run.simulation import simulate

    start = time.perf_counter()
    ds = None
    result = out or ""
    try:
        # the files are written here, not through Dask: on a worker, xarray would otherwise
        # take a cluster-wide lock, and with it a client that outlives a cluster shut down
        with threads_mod.using(threads), dask.config.set(scheduler="synchronous"):
            # the sweep owns its runs' files: an unfinished result is run again
            ds = simulate(scenario, out=out, resume=out is not None and is_zarr(out),
                          overwrite=True, compress=compress, history=history)
        row = summary_row(ds)
    except SimulationError as exc:
        ds = exc.partial
        row = summary_row(ds) if ds is not None else {}
        stopped = str(exc).startswith("interrupted")
        row.update(status="interrupted" if stopped else "failed", error=str(exc))
        if exc.signal is not None:
            row["signal"] = int(exc.signal)
        result = str(exc.written) if exc.written is not None else ""
    except ScenarioError as exc:
        row = {"status": "invalid", "error": str(exc)}
        result = ""
    except Exception as exc:  # a bug must not stop the other runs: report it in the index
        row = {"status": "error", "error": f"{type(exc).__name__}: {one_line(exc)}"}
        result = ""
    row.setdefault("wall_seconds", time.perf_counter() - start)
    row["result"] = result
    row["reused"] = False
    if keep and ds is not None:
        row["dataset"] = ds.load()
    return row


def reused_row(path: Path, keep: bool) -> dict[str, Any] | None:
    """The row of a run whose result already exists, or ``None`` if it must run (again)."""
    from grainflow.io import open_result

    if not path.exists():
        return None
    if not (path.is_file() or path.is_dir()):
        return None  # not a result (the run refuses to replace it, in its row)
    try:
        ds = open_result(path)
        row = summary_row(ds)
    except Exception:  # unreadable or damaged: run it again
        return None
    if row["status"] not in FINISHED:
        return None  # failed or stopped before its end: run it again
    row.update(result=str(path), reused=True)
    if keep:
        row["dataset"] = ds
    return row


def client_for(scheduler: str | None, workers: int | None, tasks: int) -> tuple[Any, Any]:
    """A Dask client and the local cluster it owns (see :func:`grainflow.many.cluster.connect`)."""
    from grainflow.many.cluster import connect

    return connect(scheduler, workers, tasks)


def run_many(
    scenarios: Sequence[Scenario | None],
    outs: Sequence[str | Path | None] | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    keep: bool = False,
    threads: int = 1,
    errors: Sequence[str] | None = None,
    on_result: Callable[[int, dict[str, Any]], None] | None = None,
    client: Any = None,
    compress: bool = True,
    history: str | None = None,
) -> list[dict[str, Any]]:
    """Run many scenarios as Dask tasks; return one summary row per scenario, in order.

    Parameters
    ----------
    scenarios
        The runs. ``None`` stands for a run whose scenario is invalid (see ``errors``).
    outs
        Result path of each run (``.nc`` or ``.zarr``), or ``None`` for no file. A run whose
        result already exists and is finished is not run again: its row is read from the file.
    scheduler
        ``None``: a LocalCluster of worker processes on this machine; ``"inline"``: this
        process, without Dask; otherwise the address of a Dask scheduler.
    workers
        Worker processes of the LocalCluster (default: the cores, at most one per run).
    keep
        Also return each run's dataset, as ``row["dataset"]`` (sent back from the worker).
    threads
        Numba threads of each run (1: the runs themselves share the cores).
    errors
        For each ``None`` in ``scenarios``, why it is invalid.
    on_result
        Called with ``(position, row)`` as each run finishes (also for reused results).
    client
        A connected :class:`dask.distributed.Client` to use instead of ``scheduler`` and
        ``workers`` (the caller closes it).
    compress, history
        How each result is written (see :func:`~grainflow.run.simulation.simulate`).

    Returns
    -------
    list of dict
        ``status`` (``completed``, ``static``, ``max_steps``, ``failed``, ``invalid``,
        ``error``, ``interrupted``, ``not run``), ``error``, ``result``, ``reused`` and the
        numbers of :data:`SUMMARY_FIELDS` for every run that has a result. An interrupted
        run's result is run again next time.
    """
    n = len(scenarios)
    paths = [None if o is None else Path(o) for o in (outs or [None] * n)]
    if len(paths) != n:
        raise ValueError("run_many: give one output path per scenario")
    rows = _known_rows(scenarios, paths, keep, errors, on_result)
    todo = [i for i, row in enumerate(rows) if row is None]

    def finish(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if on_result is not None:
            on_result(i, row)

    def args(i: int) -> tuple[Any, ...]:
        path = paths[i]
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
        return (scenarios[i], None if path is None else str(path), keep, threads, compress,
                history)

    if todo and scheduler == INLINE and client is None:
        for i in todo:
            finish(i, run_member(*args(i)))
            if rows[i]["status"] == "interrupted":  # type: ignore[index]
                break  # Ctrl-C: the runs not started stay "not run"
    elif todo:
        _on_dask(todo, args, finish, scheduler, workers, client)
    return [r if r is not None else {"status": "not run", "error": "", "result": "",
                                     "reused": False} for r in rows]


def _known_rows(scenarios: Sequence[Scenario | None], paths: Sequence[Path | None], keep: bool,
                errors: Sequence[str] | None,
                on_result: Callable[[int, dict[str, Any]], None] | None
                ) -> list[dict[str, Any] | None]:
    """The rows known before anything runs: invalid scenarios and finished results (reported
    through ``on_result``); ``None`` for the runs to make."""
    rows: list[dict[str, Any] | None] = [None] * len(scenarios)
    bad = iter(errors or [])
    for i, (scenario, path) in enumerate(zip(scenarios, paths, strict=True)):
        if scenario is None:
            rows[i] = {"status": "invalid", "error": next(bad, "invalid scenario"),
                       "result": "", "reused": False}
        elif path is not None and (row := reused_row(path, keep)) is not None:
            rows[i] = row
        else:
            continue
        if on_result is not None:
            on_result(i, rows[i])  # type: ignore[arg-type]
    return rows


def _on_dask(todo: Sequence[int], args: Callable[[int], tuple[Any, ...]],
             finish: Callable[[int, dict[str, Any]], None], scheduler: str | None,
             workers: int | None, client: Any) -> None:
    """Run the members ``todo`` as Dask tasks, finishing each as it comes back."""
    from dask.distributed import as_completed

    own = client is None
    cluster = None
    if own:
        client, cluster = client_for(scheduler, workers, len(todo))
    futures: dict[Any, int] = {}
    try:
        for i in todo:
            futures[client.submit(run_member, *args(i), pure=False)] = i
        for future in as_completed(list(futures), loop=client.loop):
            i = futures[future]
            try:
                row = future.result()
            except Exception as exc:  # the worker died, or the task could not be sent
                row = {"status": "error", "error": f"{type(exc).__name__}: {exc}",
                       "result": "", "reused": False}
            finish(i, row)
    finally:
        for future in futures:
            future.cancel()
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
