"""Studies of the paper's claims that need many runs: mesh convergence and mass versus beta.

* :func:`convergence` -- Section 6: the scenario on a sequence of meshes; for consecutive
  meshes the sup-norm and L1 differences of ``u`` and ``v`` at a time ``T`` (the finer result
  interpolated to the coarser mesh) and the observed rate.
* :func:`mass_vs_beta` -- the closing remark of Section 7: for each ``beta``, the change of
  the total mass corrected for the source input and the edge outflow (the ledger error at the
  end) over the matter there was or was poured in (initial mass + inflow), per model.

Both are studies of 1-D tables; a 2-D scenario is refused in one line.

Every run of a study goes through :func:`run_all`, one function that turns a list of
scenarios into a list of results. It is the sweeps' machinery
(:func:`grainflow.many.runner.run_many`): one after the other in this process by default, or
as Dask tasks on a local cluster of worker processes (``workers=N``) or on an existing cluster
(``scheduler="tcp://host:8786"``).
"""

from __future__ import annotations

import csv
import itertools
import math
import signal
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from grainflow.errors import ScenarioError
from grainflow.grids import Grid1D
from grainflow.io import atomic_file
from grainflow.models import MODELS
from grainflow.scenarios import Scenario

__all__ = [
    "STUDY_MODELS",
    "ConvergenceRow",
    "ConvergenceStudy",
    "MassStudy",
    "available_models",
    "convergence",
    "mass_vs_beta",
    "mesh_difference",
    "run_all",
]

#: The 1-D models the studies compare by default, in this order, where they are registered:
#: both discrete variants, Hadeler-Kuttler and the modified model (all have a ``beta``).
STUDY_MODELS: tuple[str, ...] = ("discrete", "discrete-conservative", "hk", "modified")


def available_models(names: Iterable[str] | None = None) -> list[str]:
    """The registered ones among ``names`` (default :data:`STUDY_MODELS`), in order."""
    return [m for m in (STUDY_MODELS if names is None else names) if m in MODELS]


def _check_1d(scenario: Scenario, study: str) -> None:
    """Refuse a 2-D scenario: the studies compare 1-D profiles and the 1-D models."""
    if getattr(scenario.grid, "ndim", 1) != 1:
        raise ScenarioError(f"{scenario.origin}: {study} is for 1-D scenarios; this table is "
                            f"{scenario.grid.ndim}-D")


def _check_models(names: Sequence[str]) -> list[str]:
    names = [m.strip() for m in names if m.strip()]
    if not names:
        raise ScenarioError("no model given")
    for m in names:
        if m not in MODELS:
            raise ScenarioError(f"unknown model {m!r} (available: {', '.join(MODELS)})")
    return names


def run_all(
    scenarios: Sequence[Scenario],
    on_done: Callable[[int, Scenario, Any], None] | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
) -> list[Any]:
    """Run every scenario; return their results in the same order.

    Parameters
    ----------
    scenarios
        The runs of a study.
    on_done
        Called as ``on_done(index, scenario, dataset)`` after each run (for progress output),
        in the order the runs finish.
    scheduler, workers
        Where the runs go (see :func:`grainflow.many.runner.run_many`). With neither, they run in
        this process one after the other; ``workers=N`` alone starts a local Dask cluster of
        ``N`` worker processes; ``scheduler`` is the address of an existing cluster.

    Returns
    -------
    list of xarray.Dataset
        One result of :func:`grainflow.simulate` per scenario.

    Raises
    ------
    SimulationError
        If a run could not finish (the first such run in the list; the others still ran).
    """
    from grainflow.errors import SimulationError
    from grainflow.many.runner import INLINE, run_many

    if scheduler is None and workers is None:
        scheduler = INLINE

    def done(k: int, row: dict[str, Any]) -> None:
        if on_done is not None and "dataset" in row and row["status"] not in ("failed", "error"):
            on_done(k, scenarios[k], row["dataset"])

    try:
        rows = run_many(scenarios, scheduler=scheduler, workers=workers, keep=True,
                        on_result=done)
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        raise SimulationError("interrupted", signal=signum) from None
    for row in rows:
        if row["status"] == "invalid":
            raise ScenarioError(row["error"])
        if row["status"] in ("failed", "error", "interrupted", "not run"):
            raise SimulationError(row["error"] or row["status"], partial=row.get("dataset"),
                                  signal=row.get("signal"))
    return [row["dataset"] for row in rows]


def _variant(scenario: Scenario, *, model: str | None = None, n: int | None = None,
             at: float | None = None, beta: float | None = None,
             cfl: float | None = None) -> Scenario:
    """A copy of ``scenario`` on another mesh, model, end time or beta.

    On another mesh a user-given ``[run] dt`` is scaled with the mesh spacing (the stable step
    already is), and a ``max_steps`` cap is dropped so that every mesh reaches the same time.
    With ``at`` the run ends at ``at`` and saves only ``0`` and ``at``; ``cfl`` sets
    ``[run] cfl``.
    """
    data = scenario.to_dict()
    run = data.setdefault("run", {})
    if model is not None:
        data["model"]["name"] = model
    if beta is not None:
        data["model"]["beta"] = float(beta)
    if cfl is not None:
        run["cfl"] = float(cfl)
    if n is not None:
        old = int(data["grid"]["n"])
        data["grid"]["n"] = int(n)
        if run.get("dt") is not None:
            run["dt"] = float(run["dt"]) * old / int(n)
        run.pop("max_steps", None)
    if at is not None:
        run["t_end"] = float(at)
        run.pop("save_every", None)
        run["save_at"] = [0.0, float(at)] if at > 0 else [0.0]
    return Scenario.from_dict(data, name=scenario.name, base_dir=scenario.base_dir,
                              origin=scenario.origin)


# --- convergence (Section 6) --------------------------------------------------------------------


def mesh_difference(coarse: Any, fine: Any, name: str, index: int = -1) -> tuple[float, float]:
    """Sup-norm and L1 norm of ``coarse - fine`` for the field ``name`` on the coarser mesh.

    The finer result is interpolated linearly to the coarser nodes (for nested meshes, such as
    doubling ones, that is the injection ``fine[::2]``); the L1 norm is the trapezoidal integral
    of ``|difference|`` over the table.
    """
    xc = coarse["x"].values
    xf = fine["x"].values
    a = coarse[name].values[index]
    b = np.interp(xc, xf, fine[name].values[index])
    d = np.abs(a - b)
    grid = Grid1D(float(coarse.attrs["length"]), int(coarse.attrs["n"]))
    return float(d.max()), grid.integrate(d)


@dataclass(frozen=True)
class ConvergenceRow:
    """Differences between two members of a series: ``coarse`` against ``fine``.

    ``coarse`` and ``fine`` are the numbers of intervals of a mesh series, or the ``cfl`` of a
    series in the time step (``fine`` is then the smaller one). The rates are those from the
    row before to this one (NaN on the first row, or where a difference is at round-off).
    """

    coarse: float
    fine: float
    sup_u: float
    l1_u: float
    sup_v: float
    l1_v: float
    rate_sup_u: float = math.nan
    rate_l1_u: float = math.nan
    rate_sup_v: float = math.nan
    rate_l1_v: float = math.nan


_NORMS = ("sup_u", "l1_u", "sup_v", "l1_v")


@dataclass
class ConvergenceStudy:
    """The result of :func:`convergence` for one model.

    ``rows`` compare consecutive members of the series, ``ref_rows`` every member with the
    reference (the finest member, or the one given): the errors and the observed order.
    """

    scenario: str
    model: str
    time: float
    parameter: str  # "n" (a mesh series) or "cfl" (a series in the time step)
    values: list[float]
    reference: float
    rows: list[ConvergenceRow]
    ref_rows: list[ConvergenceRow] = field(default_factory=list)
    runs: list[dict[str, Any]] = field(default_factory=list)
    mesh: int | None = None  # the mesh of a cfl series

    @property
    def ns(self) -> list[int]:
        """The meshes of a mesh series."""
        return [int(v) for v in self.values] if self.parameter == "n" else []

    def _label(self, value: float) -> str:
        return f"{int(value):d}" if self.parameter == "n" else f"{value:g}"

    def table(self) -> str:
        """The differences, the errors against the reference and the rates, as text."""
        what = ("meshes (finer interpolated to the coarser)" if self.parameter == "n" else
                f"time steps (cfl, on n = {self.mesh})")
        unit = "log(e_prev/e)/log(n/n_prev)" if self.parameter == "n" else \
            "log(e_prev/e)/log(cfl_prev/cfl)"
        head = (f"{self.scenario}, model {self.model}, T = {self.time:g}: series in {what}\n"
                f"(rate: {unit}, from the previous row to this one)\n")
        cols = ("a -> b", "sup|du|", "rate", "L1|du|", "rate", "sup|dv|", "rate",
                "L1|dv|", "rate")
        lines = [head.rstrip("\n")]
        for title, rows in (("consecutive members", self.rows),
                            (f"against the reference {self.parameter} = "
                             f"{self._label(self.reference)}", self.ref_rows)):
            if not rows:
                continue
            lines.append(f"{title}:")
            lines.append(f"{cols[0]:>15s} " + " ".join(f"{c:>10s}" for c in cols[1:]))
            for r in rows:
                cells = [f"{self._label(r.coarse):>6s} -> {self._label(r.fine):<6s}"]
                for norm in _NORMS:
                    cells.append(f"{getattr(r, norm):10.3e}")
                    rate = getattr(r, f"rate_{norm}")
                    cells.append(f"{rate:10.2f}" if math.isfinite(rate) else f"{'-':>10s}")
                lines.append(f"{cells[0]:>15s} " + " ".join(f"{c:>10s}" for c in cells[1:]))
        for run in self.runs:
            lines.append(
                f"  {self.parameter}={self._label(run['value']):<6s} steps {run['steps']:<8d} "
                f"rejected {run['rejected_steps']:<5d} status {run['status']:<10s} max slope "
                f"{run['max_slope']:.6g}  ledger {run['ledger_error']:+.3e}"
            )
        return "\n".join(lines)

    def records(self) -> list[dict[str, Any]]:
        """One dictionary per row (``compared``: ``next`` or ``reference``), for CSV output."""
        out = []
        for compared, rows in (("next", self.rows), ("reference", self.ref_rows)):
            for r in rows:
                rec: dict[str, Any] = {"scenario": self.scenario, "model": self.model,
                                       "time": self.time, "parameter": self.parameter,
                                       "compared": compared}
                rec.update(r.__dict__)
                if self.parameter == "n":
                    rec["coarse"], rec["fine"] = int(r.coarse), int(r.fine)
                out.append(rec)
        return out


def _rate(e_k: float, e_next: float, ratio: float, floor: float = 0.0) -> float:
    """``log(e_k/e_next)/log(ratio)``; NaN when either difference is at round-off level."""
    if not (e_k > floor and e_next > floor and ratio > 1):
        return math.nan
    return math.log(e_k / e_next) / math.log(ratio)


def _with_rates(rows: list[ConvergenceRow], floor: float) -> list[ConvergenceRow]:
    """The rows with the rate from each row to the next on the later row."""
    out = list(rows[:1])
    for a, b in itertools.pairwise(rows):
        ratio = (b.coarse / a.coarse) if b.coarse > a.coarse else (a.coarse / b.coarse)
        out.append(ConvergenceRow(**{**b.__dict__, **{
            f"rate_{norm}": _rate(getattr(a, norm), getattr(b, norm), ratio, floor)
            for norm in _NORMS}}))
    return out


def _compare(a: Any, b: Any, coarse: float, fine: float) -> ConvergenceRow:
    su, lu = mesh_difference(a, b, "u")
    sv, lv = mesh_difference(a, b, "v")
    return ConvergenceRow(coarse, fine, su, lu, sv, lv)


def convergence(
    scenario: Scenario,
    ns: Sequence[int] | None = None,
    model: str | None = None,
    at: float | None = None,
    on_done: Callable[[int, Scenario, Any], None] | None = None,
    *,
    reference: float | None = None,
    cfls: Sequence[float] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
) -> ConvergenceStudy:
    """Run ``scenario`` on a series of meshes (or of time steps) and compare at time ``at``.

    Parameters
    ----------
    scenario
        A 1-D scenario.
    ns
        Increasing numbers of intervals, e.g. ``[50, 100, 200, 400, 800]``; with ``cfls``, at
        most one (the mesh of that series; default the scenario's).
    model
        Model to run (default: the scenario's).
    at
        Time ``T`` of the comparison (default: the scenario's ``t_end``).
    on_done, scheduler, workers
        Passed to :func:`run_all`.
    reference
        The member every other one is compared with: a finer ``n`` (a mesh series) or a
        smaller ``cfl`` (a series in the step); default the finest member of the series. A
        reference outside the series is run as well.
    cfls
        A series in the time step instead: decreasing values of ``[run] cfl`` on one mesh.

    Returns
    -------
    ConvergenceStudy

    Notes
    -----
    For consecutive members ``k < k+1`` the rows give
    ``e_k = || u^{(k)}(T) - I_k u^{(k+1)}(T) ||`` in the sup norm and in L1 (``I_k``: linear
    interpolation to the coarser nodes; the identity on one mesh), and the same for ``v``; the
    rows against the reference give ``E_k = || u^{(k)}(T) - I_k u^{ref}(T) ||``. The observed
    rate is ``log(e_k / e_{k+1}) / log(h_k / h_{k+1})`` with ``h`` the mesh spacing or the
    step (``cfl`` times the stable step, Remark 4.1), ``log2`` of the ratio when the series
    halves it: if the results converge like ``C h^p``, so do the differences, with the same
    ``p``. It is given on the row of the later member (the first row has none). No rate is
    given where a difference is at round-off level (below ``1e-10`` of the initial
    ``max(u + v)``). In a mesh series the time step follows the mesh (``cfl`` fixed); a
    ``[run] dt`` of the scenario is scaled with ``dx``. Section 6 proves uniform convergence of
    ``u`` along a subsequence only; the tables show what the whole sequence does.
    """
    _check_1d(scenario, "the convergence study")
    model = model or scenario.model
    _check_models([model])
    t = scenario.run.t_end if at is None else float(at)
    if not (math.isfinite(t) and t >= 0):
        raise ScenarioError(f"--at must be a time >= 0, got {t}")
    mesh: int | None = None
    if cfls is not None:
        values = [float(c) for c in cfls]
        if len(values) < 2:
            raise ScenarioError("a series in the time step needs at least two cfl values "
                                "(e.g. --cfl 0.9,0.45,0.225)")
        if any(not (0 < c <= 1) for c in values) or any(b >= a for a, b in
                                                       itertools.pairwise(values)):
            raise ScenarioError(f"cfl values must be decreasing numbers in (0, 1], got {values}")
        if ns is not None and len(ns) > 1:
            raise ScenarioError("a series in the time step runs on one mesh: give one --n")
        mesh = int(ns[0]) if ns else int(scenario.grid.n)  # type: ignore[arg-type]
        ref = values[-1] if reference is None else float(reference)
        if not (0 < ref <= values[-1]):
            raise ScenarioError(f"the reference cfl must lie in (0, {values[-1]:g}] (the "
                                f"smallest of the series), got {ref:g}")
        members = values if ref == values[-1] else [*values, ref]
        runs = [_variant(scenario, model=model, n=mesh, at=t, cfl=c) for c in members]
        parameter = "cfl"
    else:
        if ns is None:
            raise ScenarioError("give the meshes (e.g. --n 50,100,200) or a cfl series")
        values = [int(n) for n in ns]
        if len(values) < 2:
            raise ScenarioError("a convergence study needs at least two meshes "
                                "(e.g. --n 50,100,200)")
        if any(n < 2 for n in values) or any(b <= a for a, b in itertools.pairwise(values)):
            raise ScenarioError(f"meshes must be increasing integers >= 2, got {values}")
        ref = values[-1] if reference is None else float(reference)
        if int(ref) != ref or ref < values[-1]:
            raise ScenarioError(f"the reference mesh must be an integer n >= {values[-1]} (the "
                                f"finest of the series), got {ref:g}")
        members = values if ref == values[-1] else [*values, int(ref)]
        runs = [_variant(scenario, model=model, n=int(n), at=t) for n in members]
        parameter = "n"
    results = run_all(runs, on_done, scheduler=scheduler, workers=workers)
    for value, ds in zip(members, results, strict=True):
        reached = float(ds["time"].values[-1])
        if abs(reached - t) > 1e-9 * max(1.0, t):
            raise ScenarioError(f"the run with {parameter}={value:g} stopped at t={reached:g} "
                                f"before T={t:g}")
    # differences below this are round-off (the stepper's own tolerances are 1e-12 of it)
    floor = 1e-10 * max(float((ds["u"].values[0] + ds["v"].values[0]).max()) for ds in results)
    rows = [_compare(results[k], results[k + 1], values[k], values[k + 1])
            for k in range(len(values) - 1)]
    ref_rows = [_compare(results[k], results[-1], values[k], ref)
                for k in range(len(values)) if values[k] != ref]
    info = []
    for value, ds in zip(members, results, strict=True):
        info.append({
            "value": value,
            "steps": int(ds.attrs["steps"]),
            "rejected_steps": int(ds.attrs["rejected_steps"]),
            "status": str(ds.attrs["status"]),
            "max_slope": float(ds["max_slope"].values.max()),
            "ledger_error": float(ds["ledger_error"].values[-1]),
        })
    return ConvergenceStudy(scenario.name, model, t, parameter, [float(v) for v in values],
                            float(ref), _with_rates(rows, floor), _with_rates(ref_rows, floor),
                            info, mesh)


@dataclass
class MassStudy:
    """The result of :func:`mass_vs_beta`.

    ``relative[model][j][k]`` is ``ledger_error(t_end) / (mass(0) + inflow(t_end))`` on the
    mesh ``ns[j]`` for ``betas[k]``: the matter the scheme created (+) or destroyed (-) over
    all the matter there was or was poured in; ``of_rolling[model][j][k]`` is the same ledger
    error over ``rolling mass(0) + inflow(t_end)``, the matter that rolled. Both are finite
    when the table starts empty under a source.
    """

    scenario: str
    betas: list[float]
    models: list[str]
    ns: list[int]
    relative: dict[str, list[list[float]]]
    of_rolling: dict[str, list[list[float]]]
    t_end: dict[str, list[list[float]]]

    def table(self) -> str:
        """The relative mass change per mesh, beta and model, as a fixed-width text table."""
        width = max(21, *(len(m) for m in self.models))
        lines = [
            f"{self.scenario}: relative change of total mass at the end, corrected for source "
            "input and edge outflow:",
            "(mass(T) - mass(0) - inflow + outflow) / (mass(0) + inflow), and in brackets the "
            "same over (rolling mass(0) + inflow)",
            f"{'n':>6s} {'beta':>8s}  " + "  ".join(f"{m:>{width}s}" for m in self.models),
        ]
        for j, n in enumerate(self.ns):
            for k, beta in enumerate(self.betas):
                cells = []
                for m in self.models:
                    pct = self.of_rolling[m][j][k]
                    cells.append(f"{self.relative[m][j][k]:+.3e} ({pct:+.1%})"
                                 if math.isfinite(pct) else f"{self.relative[m][j][k]:+.3e}")
                lines.append(f"{n:>6d} {beta:8.4g}  " + "  ".join(f"{c:>{width}s}"
                                                                  for c in cells))
        return "\n".join(lines)

    def records(self) -> list[dict[str, Any]]:
        """One dictionary per (model, n, beta), for CSV output."""
        return [
            {"scenario": self.scenario, "model": m, "n": n, "beta": b,
             "relative_mass_change": self.relative[m][j][k],
             "of_rolling_mass_and_inflow": self.of_rolling[m][j][k],
             "t_end": self.t_end[m][j][k]}
            for m in self.models for j, n in enumerate(self.ns)
            for k, b in enumerate(self.betas)
        ]


def mass_vs_beta(
    scenario: Scenario,
    betas: Sequence[float],
    models: Sequence[str] | None = None,
    on_done: Callable[[int, Scenario, Any], None] | None = None,
    *,
    ns: Sequence[int] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
) -> MassStudy:
    """Run ``scenario`` for each mesh, ``beta`` and model; report the corrected mass change.

    Parameters
    ----------
    scenario
        The scenario (its other parameters are kept).
    betas
        Values of ``beta``, each ``>= 0``.
    models
        Models to compare (default: those of :data:`STUDY_MODELS` that are registered).
    on_done, scheduler, workers
        Passed to :func:`run_all`.
    ns
        Meshes (numbers of intervals) to run each beta on, e.g. ``[100, 200, 400, 800]``:
        whether the scheme's mass defect vanishes as ``dx -> 0``. Default: the scenario's.

    Returns
    -------
    MassStudy

    Notes
    -----
    The number reported is ``(mass(T) - mass(0) - inflow(T) + outflow(T)) / (mass(0) +
    inflow(T))``, the dataset's ``ledger_error`` at the end over the matter that was there or
    was poured in: zero for a model that conserves mass, whatever pours in or falls off the
    edges. The second number divides the same by ``rolling mass(0) + inflow(T)``; on a table
    that starts empty under a source (``conveyor``) both are the fraction of the poured matter
    the scheme created or destroyed. The closing remark of Section 7 says that
    the conservation of mass by the models "is linked to the value of beta"; the
    ``discrete-conservative`` variant is built so that it is not.
    """
    _check_1d(scenario, "the mass-vs-beta study")
    betas = [float(b) for b in betas]
    if not betas:
        raise ScenarioError("give at least one beta")
    for b in betas:
        if not (math.isfinite(b) and b >= 0):
            raise ScenarioError(f"beta must be a number >= 0, got {b:g}")
    meshes = [int(scenario.grid.n)] if ns is None else [int(n) for n in ns]  # type: ignore
    if not meshes or any(n < 2 for n in meshes):
        raise ScenarioError(f"meshes must be integers >= 2, got {meshes}")
    models = _check_models(list(models)) if models is not None else available_models()
    keys = [(m, j, k) for m in models for j in range(len(meshes)) for k in range(len(betas))]
    runs = [_variant(scenario, model=m, beta=betas[k], n=meshes[j]) for m, j, k in keys]
    results = run_all(runs, on_done, scheduler=scheduler, workers=workers)

    def table() -> dict[str, list[list[float]]]:
        return {m: [[math.nan] * len(betas) for _ in meshes] for m in models}

    relative, rolling, ends = table(), table(), table()
    for (m, j, k), sc, ds in zip(keys, runs, results, strict=True):
        ledger = float(ds["ledger_error"].values[-1])
        m0 = float(ds["mass"].values[0])
        poured = float(ds["inflow"].values[-1])
        v_mass = sc.grid.integrate(sc.initial_state()[1])
        relative[m][j][k] = ledger / (m0 + poured) if m0 + poured > 0 else math.nan
        rolling[m][j][k] = ledger / (v_mass + poured) if v_mass + poured > 0 else math.nan
        ends[m][j][k] = float(ds["time"].values[-1])
    return MassStudy(scenario.name, betas, list(models), meshes, relative, rolling, ends)


def write_csv(records: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write dictionaries with the same keys as a CSV file, atomically."""
    path = Path(path)
    with atomic_file(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        if records:
            writer = csv.DictWriter(fh, fieldnames=list(records[0]))
            writer.writeheader()
            for rec in records:
                writer.writerow({k: (repr(v) if isinstance(v, float) else v)
                                 for k, v in rec.items()})
    return path
