"""Many runs: parameter sweeps and lists of scenarios, as tasks on Dask.

A sweep file names a base scenario and the keys to vary::

    base = "pile.toml"          # a scenario file (relative to this file) or an example's name
    [vary]
    "model.beta" = [0.25, 0.5, 1, 2, 4]
    "model.name" = ["discrete", "discrete-conservative"]
    [set]                       # optional: keys changed in every run
    "run.t_end" = 2.0

A top-level ``format = "zarr"`` writes each run's result as a Zarr store, frame by frame with
checkpoints (see :func:`grainflow.run.simulation.simulate`), so that a long run of an interrupted
sweep continues from its checkpoint instead of starting again; the default is ``"nc"``.

Every combination of the ``[vary]`` values is one run. :func:`~grainflow.many.runner.run_many`
(:mod:`grainflow.many.runner`) is the machinery underneath (the studies use it too): each run
is one Dask task that calls
:func:`grainflow.run.simulation.simulate` and writes its own result file. With no scheduler the
tasks go to a :class:`dask.distributed.LocalCluster` of worker processes on this machine; with
an address (``tcp://host:8786``) to an existing Dask cluster, whose workers must have grainflow
installed and see the same file system (scenario files, output folder); with ``"inline"`` they
run one after another in this process, without Dask.

A run whose result file already exists and holds a finished run is not run again (its summary
is read from the file), so an interrupted sweep resumes where it stopped; a run that failed or
was interrupted is run again. A run that fails, or whose scenario is
invalid, is reported with its error and does not stop the others. :func:`run_sweep` writes the
index ``sweep.nc``: the varied keys are its dimensions and each run's summary diagnostics its
variables.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import re
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError, SimulationError, did_you_mean, one_line
from grainflow.many.runner import (
    INLINE,
    SUMMARY_FIELDS,
    client_for,
    reused_row,
    run_many,
    run_member,
    summary_row,
)
from grainflow.scenarios import SCHEMA, Scenario, read_toml

__all__ = [
    "INLINE",
    "SUMMARY_FIELDS",
    "Member",
    "Sweep",
    "run_many",
    "run_member",
    "run_sweep",
    "summary_row",
]

_TOP_KEYS = {
    "base": "the base scenario: a file (relative to the sweep file) or an example's name",
    "vary": "table of dotted scenario keys -> lists of values",
    "set": "table of dotted scenario keys -> one value for every run",
    "title": "a one-line title",
    "description": "what the sweep shows",
    "format": "result files: \"nc\" (default) or \"zarr\" (frame by frame, runs resume)",
}


def _check_key(dotted: str, where: str) -> None:
    section, _, key = dotted.partition(".")
    all_keys = [f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys]
    if section not in SCHEMA or key not in SCHEMA[section]:
        hint = did_you_mean(dotted, all_keys, cutoff=0.5)
        raise ScenarioError(
            f"{where}: {dotted!r} is not a scenario key{hint} "
            "(keys are 'section.key', e.g. 'model.beta')"
        )


def _coordinate(values: Sequence[Any], where: str) -> np.ndarray:
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float | str):
            raise ScenarioError(f"{where}: values must be numbers or strings, got {v!r}")
    kinds = {isinstance(v, str) for v in values}
    if len(kinds) > 1:
        raise ScenarioError(f"{where}: mixes numbers and strings")
    seen: set[Any] = set()
    for v in values:
        if v in seen:
            raise ScenarioError(f"{where}: value {v!r} is given twice")
        seen.add(v)
    if kinds == {True}:
        return np.asarray(values, dtype=object).astype(str)
    if all(isinstance(v, int) for v in values):
        return np.asarray(values, dtype=np.int64)
    return np.asarray(values, dtype=np.float64)


def _slug(value: Any) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_")[:32] or "_"


@dataclass(frozen=True)
class Member:
    """One run of a sweep.

    Attributes
    ----------
    index
        Its position on the sweep's grid (one index per varied key).
    values
        The varied keys and their values for this run.
    name
        File stem of its result: the varied values and a hash of the full scenario.
    scenario
        The scenario to run, or ``None`` if these values make it invalid.
    error
        Why the scenario is invalid (``""`` if it is valid).
    """

    index: tuple[int, ...]
    values: dict[str, Any]
    name: str
    scenario: Scenario | None
    error: str = ""


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: a base scenario and the values of the keys it varies.

    Build one with :meth:`from_toml` or :meth:`from_dict`.
    """

    base: Scenario
    vary: dict[str, tuple[Any, ...]]
    fixed: dict[str, Any] = field(default_factory=dict)
    origin: str = "sweep"
    text: str = ""
    format: str = "nc"

    @classmethod
    def from_toml(cls, path: str | Path) -> Sweep:
        """Read and validate a sweep file."""
        path = Path(path)
        text, data = read_toml(path, "sweep")
        return cls.from_dict(data, base_dir=path.parent, origin=str(path), text=text)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | Path | None = None,
                  origin: str = "sweep", text: str = "") -> Sweep:
        """Validate a sweep given as nested dictionaries (the parsed TOML)."""
        from grainflow.examples import example_path

        for key in data:
            if key not in _TOP_KEYS:
                hint = did_you_mean(key, list(_TOP_KEYS), cutoff=0.5)
                raise ScenarioError(f"{origin}: unknown key {key!r}{hint} "
                                    f"(valid: {', '.join(_TOP_KEYS)})")
        fmt = data.get("format", "nc")
        if fmt not in ("nc", "zarr"):
            raise ScenarioError(f"{origin}: 'format' must be \"nc\" or \"zarr\", got {fmt!r}")
        for key in ("title", "description"):
            if key in data and not isinstance(data[key], str):
                raise ScenarioError(f"{origin}: {key!r} must be a string")
        base = data.get("base")
        if not isinstance(base, str) or not base:
            raise ScenarioError(f"{origin}: 'base' must name the base scenario, e.g. "
                                "base = \"pile.toml\"")
        folder = Path(base_dir) if base_dir is not None else Path.cwd()
        base_path = Path(base) if Path(base).is_absolute() else folder / base
        if not base_path.exists() and not base.endswith(".toml"):
            base_path = example_path(base)
        scenario = Scenario.from_toml(base_path)
        tables: dict[str, dict[str, Any]] = {}
        for name in ("vary", "set"):
            table = data.get(name, {})
            if not isinstance(table, Mapping):
                raise ScenarioError(f"{origin}: [{name}] must be a table of dotted keys")
            for dotted in table:
                _check_key(dotted, f"{origin} [{name}]")
            tables[name] = dict(table)
        if not tables["vary"]:
            raise ScenarioError(f"{origin}: [vary] is missing or empty: give at least one key "
                                "with a list of values, e.g. \"model.beta\" = [0.5, 1, 2]")
        both = sorted(set(tables["vary"]) & set(tables["set"]))
        if both:
            raise ScenarioError(f"{origin}: {both[0]!r} is in both [vary] and [set]")
        vary: dict[str, tuple[Any, ...]] = {}
        for dotted, values in tables["vary"].items():
            where = f"{origin} [vary] {dotted!r}"
            if not isinstance(values, list) or not values:
                raise ScenarioError(f"{where}: give a non-empty list of values")
            _coordinate(values, where)
            vary[dotted] = tuple(values)
        if tables["set"]:
            scenario = scenario.with_overrides(tables["set"])
        return cls(base=scenario, vary=vary, fixed=tables["set"], origin=origin, text=text,
                   format=fmt)

    @property
    def dims(self) -> tuple[str, ...]:
        """The varied keys: the dimensions of the index."""
        return tuple(self.vary)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each varied key."""
        return tuple(len(v) for v in self.vary.values())

    def coords(self) -> dict[str, np.ndarray]:
        """The values of each varied key, as index coordinates."""
        return {k: _coordinate(list(v), k) for k, v in self.vary.items()}

    def members(self) -> list[Member]:
        """Every run of the sweep, in C order of :attr:`shape`."""
        out = []
        keys = self.dims
        for index in itertools.product(*(range(n) for n in self.shape)):
            values = {k: self.vary[k][i] for k, i in zip(keys, index, strict=True)}
            slug = "_".join(f"{k.rpartition('.')[2]}-{_slug(v)}" for k, v in values.items())
            try:
                scenario: Scenario | None = self.base.with_overrides(values)
                error = ""
            except ScenarioError as exc:
                scenario, error = None, str(exc)
            except Exception as exc:  # whatever these values make fail: a row, not the end
                scenario, error = None, f"{type(exc).__name__}: {one_line(exc)}"
            assert scenario is not None or error
            text = scenario.to_toml() if scenario is not None else repr(sorted(values.items()))
            digest = hashlib.sha1(text.encode()).hexdigest()[:8]
            out.append(Member(index, values, f"{slug}-{digest}", scenario, error))
        return out


def _index(sweep: Sweep, members: Sequence[Member], rows: Sequence[dict[str, Any] | None],
           out_dir: Path) -> Any:
    import xarray as xr

    from grainflow import __version__

    shape = sweep.shape
    dims = sweep.dims
    data: dict[str, Any] = {}
    numbers = {k: np.full(shape, math.nan) for k in SUMMARY_FIELDS}
    texts = {k: np.full(shape, "", dtype=object) for k in ("status", "error", "result")}
    reused = np.zeros(shape, dtype=np.int8)
    for member, row in zip(members, rows, strict=True):
        row = row or {"status": "not run"}
        for k in SUMMARY_FIELDS:
            if k in row:
                numbers[k][member.index] = row[k]
        for k in texts:
            value = str(row.get(k, ""))
            if k == "result" and value:
                try:
                    value = str(Path(value).relative_to(out_dir))
                except ValueError:
                    pass
            texts[k][member.index] = value
        reused[member.index] = int(bool(row.get("reused", False)))
    for k, values in numbers.items():
        data[k] = (dims, values, {"long_name": SUMMARY_FIELDS[k]})
    data["status"] = (dims, texts["status"].astype(str),
                      {"long_name": "how the run ended (completed, static, max_steps, failed, "
                                    "invalid, error, interrupted, not run)"})
    data["error"] = (dims, texts["error"].astype(str), {"long_name": "why the run failed"})
    data["result"] = (dims, texts["result"].astype(str),
                      {"long_name": "result file, relative to the sweep's folder"})
    data["reused"] = (dims, reused, {"long_name": "1 if the result existed and was not rerun"})
    ds = xr.Dataset(data, coords=sweep.coords())
    ds.attrs.update(
        sweep=sweep.text,
        sweep_file=sweep.origin,
        base_scenario=sweep.base.to_toml(),
        varied=", ".join(dims),
        grainflow_version=__version__,
    )
    return ds


def run_sweep(
    sweep: Sweep | str | Path,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_result: Callable[[Member, dict[str, Any], int, int], None] | None = None,
    index_every: float = 5.0,
    compress: bool = True,
    history: str | None = None,
) -> Any:
    """Run every member of a sweep; write ``out_dir/sweep.nc`` and one result per run.

    Parameters
    ----------
    sweep
        A :class:`Sweep` or the path of a sweep file.
    out_dir
        Output folder: ``runs/<name>.nc`` for each run, ``sweep.nc`` for the index.
    scheduler, workers
        Where the tasks run (see :func:`run_many`).
    on_result
        Called with ``(member, row, done, total)`` as each run finishes.
    index_every
        Rewrite the index at most this often (seconds) while the sweep goes, and at the end.
    compress, history
        How the results are written (see :func:`~grainflow.run.simulation.simulate`).

    Returns
    -------
    xarray.Dataset
        The index: the varied keys as dimensions; ``status``, ``error``, ``result``,
        ``reused`` and the numbers of :data:`SUMMARY_FIELDS` for each run.

    Raises
    ------
    ScenarioError
        If the Dask cluster cannot be reached or started, or another sweep writes ``out_dir``
        (its index is locked): nothing is written then.
    SimulationError
        If SIGINT or SIGTERM stopped the sweep (``err.signal``; ``err.partial`` is the index,
        written with every run that finished).
    """
    from grainflow.many.cluster import Interrupted, interruptible
    from grainflow.run import outputs

    if not isinstance(sweep, Sweep):
        sweep = Sweep.from_toml(sweep)
    out_dir = Path(out_dir)
    members = sweep.members()
    valid = [m for m in members if m.scenario is not None]
    outs: list[str | Path | None] = [out_dir / "runs" / f"{m.name}.{sweep.format}"
                                     for m in valid]
    client = cluster = None
    with interruptible():
        try:
            # connect to (or start) the cluster before anything is written: a bad address
            # leaves no output folder behind
            if scheduler != INLINE:
                pending = sum(1 for o in outs
                              if o is not None and reused_row(Path(o), False) is None)
                if pending:
                    client, cluster = client_for(scheduler, workers, pending)
            with outputs.claimed(out_dir / "sweep.nc"):  # one sweep writes a folder at a time
                return _run_sweep(sweep, out_dir, members, valid, outs, client, on_result,
                                  index_every, {"compress": compress, "history": history})
        except Interrupted as exc:  # before the runs started, or between two of them
            name = signal.Signals(exc.signum).name
            raise SimulationError(f"sweep interrupted by {name}", signal=exc.signum) from None
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
            _tidy(outs)  # after a stop: the runs stopped with their workers, or mid-start


def _tidy(outs: Sequence[str | Path | None]) -> None:
    """Remove the locks and temporary files of runs that were stopped with their workers."""
    from grainflow import locks
    from grainflow.io import remove_litter

    for out in outs:
        if out is None or not locks.lock_path(out).exists():
            continue
        try:
            with locks.hold(out):  # taken over only where no live run holds it
                remove_litter(out)
        except ScenarioError:
            pass


def _run_sweep(sweep: Sweep, out_dir: Path, members: list[Member], valid: list[Member],
               outs: list[str | Path | None], client: Any,
               on_result: Callable[[Member, dict[str, Any], int, int], None] | None,
               index_every: float, how: dict[str, Any]) -> Any:
    """The body of :func:`run_sweep`, once the cluster (if any) is connected."""
    from grainflow.io import write
    from grainflow.many.cluster import Interrupted

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"{out_dir}: cannot create the output folder ({exc})") from None
    rows: list[dict[str, Any] | None] = [None] * len(members)
    position = {id(m): k for k, m in enumerate(members)}
    order = [position[id(m)] for m in valid] + [
        position[id(m)] for m in members if m.scenario is None
    ]
    done = [0]
    last = [time.monotonic()]
    index_path = out_dir / "sweep.nc"

    def record(i: int, row: dict[str, Any]) -> None:
        k = order[i]
        rows[k] = row
        done[0] += 1
        if on_result is not None:
            on_result(members[k], row, done[0], len(members))
        if time.monotonic() - last[0] >= index_every:
            write(_index(sweep, members, rows, out_dir), index_path)
            last[0] = time.monotonic()

    scenarios: list[Scenario | None] = [m.scenario for m in valid]
    scenarios += [None] * (len(members) - len(valid))
    outs = outs + [None] * (len(members) - len(valid))
    errors = [m.error for m in members if m.scenario is None]
    stopped: int | None = None
    try:
        run_many(scenarios, outs, scheduler=INLINE if client is None else None, errors=errors,
                 on_result=record, client=client, **how)
    except Interrupted as exc:  # the index is written all the same
        stopped = exc.signum
    index = _index(sweep, members, rows, out_dir)
    write(index, index_path)
    stopped = stopped or next((int(r["signal"]) for r in rows if r and r.get("signal")), None)
    if stopped is not None:
        name = signal.Signals(stopped).name
        raise SimulationError(f"sweep interrupted by {name}", partial=index, signal=stopped,
                              written=index_path)
    return index
