"""Studies of the paper's claims that need many runs: mesh convergence and mass versus beta.

* :func:`convergence` -- Section 6: the scenario on a sequence of meshes; for consecutive
  meshes the sup-norm and L1 differences of ``u`` and ``v`` at a time ``T`` (the finer result
  interpolated to the coarser mesh) and the observed rate.
* :func:`mass_vs_beta` -- the closing remark of Section 7: for each ``beta``, the change of
  the total mass corrected for the source input and the edge outflow (the ledger error at the
  end) over the matter there was or was poured in (initial mass + inflow), per model.

Both are studies of 1-D tables; a 2-D scenario is refused in one line.

Every run of a study goes through :func:`run_all`, one function that turns a list of
scenarios into a list of results. It is the sweeps' machinery (:func:`grainflow.sweeps.run_many`):
one after the other in this process by default, or as Dask tasks on a local cluster of worker
processes (``workers=N``) or on an existing cluster (``scheduler="tcp://host:8786"``).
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
from grainflow.scenario import Scenario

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
        Where the runs go (see :func:`grainflow.sweeps.run_many`). With neither, they run in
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
    from grainflow.sweeps import INLINE, run_many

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
             at: float | None = None, beta: float | None = None) -> Scenario:
    """A copy of ``scenario`` on another mesh, model, end time or beta.

    On another mesh a user-given ``[run] dt`` is scaled with the mesh spacing (the stable step
    already is), and a ``max_steps`` cap is dropped so that every mesh reaches the same time.
    With ``at`` the run ends at ``at`` and saves only ``0`` and ``at``.
    """
    data = scenario.to_dict()
    run = data.setdefault("run", {})
    if model is not None:
        data["model"]["name"] = model
    if beta is not None:
        data["model"]["beta"] = float(beta)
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
    """Differences between the results on two consecutive meshes ``n_coarse < n_fine``."""

    n_coarse: int
    n_fine: int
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
    """The result of :func:`convergence` for one model."""

    scenario: str
    model: str
    time: float
    ns: list[int]
    rows: list[ConvergenceRow]
    runs: list[dict[str, Any]] = field(default_factory=list)

    def table(self) -> str:
        """The differences and rates as a fixed-width text table."""
        head = (f"{self.scenario}, model {self.model}, T = {self.time:g}: differences between "
                "consecutive meshes (finer interpolated to the coarser) and observed rates\n")
        head += ("(rate: log(e_prev/e)/log(n_fine/n_coarse), from the previous pair to this "
                 "one)\n")
        cols = ("  n -> 2n  ", "sup|du|", "rate", "L1|du|", "rate", "sup|dv|", "rate",
                "L1|dv|", "rate")
        lines = [head + " ".join(f"{c:>10s}" for c in cols)]
        for r in self.rows:
            cells = [f"{r.n_coarse:>4d} ->{r.n_fine:>4d}"]
            for norm in _NORMS:
                cells.append(f"{getattr(r, norm):10.3e}")
                rate = getattr(r, f"rate_{norm}")
                cells.append(f"{rate:10.2f}" if math.isfinite(rate) else f"{'-':>10s}")
            lines.append(" ".join(f"{c:>10s}" for c in cells))
        for run in self.runs:
            lines.append(
                f"  n={run['n']:<5d} steps {run['steps']:<8d} rejected {run['rejected_steps']:<5d}"
                f" status {run['status']:<10s} max slope {run['max_slope']:.6g}"
                f"  ledger {run['ledger_error']:+.3e}"
            )
        return "\n".join(lines)

    def records(self) -> list[dict[str, Any]]:
        """One dictionary per row, for CSV output."""
        out = []
        for r in self.rows:
            rec: dict[str, Any] = {"scenario": self.scenario, "model": self.model,
                                   "time": self.time}
            rec.update(r.__dict__)
            out.append(rec)
        return out


def _rate(e_k: float, e_next: float, ratio: float, floor: float = 0.0) -> float:
    """``log(e_k/e_next)/log(ratio)``; NaN when either difference is at round-off level."""
    if not (e_k > floor and e_next > floor and ratio > 1):
        return math.nan
    return math.log(e_k / e_next) / math.log(ratio)


def convergence(
    scenario: Scenario,
    ns: Sequence[int],
    model: str | None = None,
    at: float | None = None,
    on_done: Callable[[int, Scenario, Any], None] | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
) -> ConvergenceStudy:
    """Run ``scenario`` on each mesh of ``ns`` and compare consecutive meshes at time ``at``.

    Parameters
    ----------
    scenario
        A 1-D scenario.
    ns
        Increasing numbers of intervals, e.g. ``[50, 100, 200, 400, 800]``.
    model
        Model to run (default: the scenario's).
    at
        Time ``T`` of the comparison (default: the scenario's ``t_end``).
    on_done, scheduler, workers
        Passed to :func:`run_all`.

    Returns
    -------
    ConvergenceStudy

    Notes
    -----
    For consecutive meshes ``n_k < n_{k+1}`` the table gives
    ``e_k = || u^{(n_k)}(T) - I_k u^{(n_{k+1})}(T) ||`` in the sup norm and in L1 (``I_k``:
    linear interpolation to the coarser nodes), and the same for ``v``. The observed rate is
    ``log(e_k / e_{k+1}) / log(n_{k+1} / n_k)``, which is ``log2(e_k / e_{k+1})`` for doubling
    meshes: if the results converge like ``C h^p``, the differences do too, with the same
    ``p``. It is given on the row of the finer pair ``(n_{k+1}, n_{k+2})`` (the first row has
    none). No rate is given where a difference is at round-off level (below ``1e-10`` of the
    initial ``max(u + v)``), as ``v`` is once the run is static. The time step is tied to the
    mesh by the stepper (``cfl`` times the model's stable step, Remark 4.1); a ``[run] dt`` of
    the scenario is scaled with ``dx``. Section 6 proves uniform convergence of ``u`` along a
    subsequence only; the table shows what the whole sequence does.
    """
    _check_1d(scenario, "the convergence study")
    ns = [int(n) for n in ns]
    if len(ns) < 2:
        raise ScenarioError("a convergence study needs at least two meshes (e.g. --n 50,100,200)")
    if any(n < 2 for n in ns) or any(b <= a for a, b in itertools.pairwise(ns)):
        raise ScenarioError(f"meshes must be increasing integers >= 2, got {ns}")
    model = model or scenario.model
    _check_models([model])
    t = scenario.run.t_end if at is None else float(at)
    if not (math.isfinite(t) and t >= 0):
        raise ScenarioError(f"--at must be a time >= 0, got {t}")
    runs = [_variant(scenario, model=model, n=n, at=t) for n in ns]
    results = run_all(runs, on_done, scheduler=scheduler, workers=workers)
    for n, ds in zip(ns, results, strict=True):
        reached = float(ds["time"].values[-1])
        if abs(reached - t) > 1e-9 * max(1.0, t):
            raise ScenarioError(f"the run on n={n} stopped at t={reached:g} before T={t:g}")
    rows = []
    for k in range(len(ns) - 1):
        su, lu = mesh_difference(results[k], results[k + 1], "u")
        sv, lv = mesh_difference(results[k], results[k + 1], "v")
        rows.append(ConvergenceRow(ns[k], ns[k + 1], su, lu, sv, lv))
    # differences below this are round-off (the stepper's own tolerances are 1e-12 of it)
    floor = 1e-10 * max(float((ds["u"].values[0] + ds["v"].values[0]).max()) for ds in results)
    # the rate from pair k to pair k+1 goes on the row of the finer pair, k+1
    for k in range(len(rows) - 1):
        ratio = ns[k + 1] / ns[k]
        a, b = rows[k], rows[k + 1]
        rows[k + 1] = ConvergenceRow(
            **{**b.__dict__,
               **{f"rate_{norm}": _rate(getattr(a, norm), getattr(b, norm), ratio, floor)
                  for norm in _NORMS}}
        )
    info = []
    for n, ds in zip(ns, results, strict=True):
        info.append({
            "n": n,
            "steps": int(ds.attrs["steps"]),
            "rejected_steps": int(ds.attrs["rejected_steps"]),
            "status": str(ds.attrs["status"]),
            "max_slope": float(ds["max_slope"].values.max()),
            "ledger_error": float(ds["ledger_error"].values[-1]),
        })
    return ConvergenceStudy(scenario.name, model, t, ns, rows, info)


def plot_convergence(studies: Sequence[ConvergenceStudy], path: str | Path) -> Path:
    """Log-log plot of the differences against the coarser mesh, one panel per layer."""
    from grainflow.plotting import _agg, save_figure

    plt = _agg()
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), squeeze=False)
    for j, layer in enumerate(("u", "v")):
        ax = axes[0, j]
        for c, st in enumerate(studies):
            n = np.array([r.n_coarse for r in st.rows], dtype=float)
            for norm, style in (("sup", "-o"), ("l1", "--s")):
                e = np.array([getattr(r, f"{norm}_{layer}") for r in st.rows])
                ok = e > 0
                if ok.any():
                    ax.plot(n[ok], e[ok], style, color=f"C{c}", ms=4,
                            label=f"{st.model}, {'sup' if norm == 'sup' else 'L1'}")
        if studies and studies[0].rows:
            n = np.array([r.n_coarse for r in studies[0].rows], dtype=float)
            scale = max((r.sup_u if layer == "u" else r.sup_v) for r in studies[0].rows) or 1.0
            ax.plot(n, scale * n[0] / n, ":", color="0.5", label="first order (1/n)")
            ax.set_xscale("log", base=2)
            ax.set_xticks(n, [f"{int(k)}" for k in n])
            ax.minorticks_off()
        ax.set_yscale("log")
        ax.set_xlabel("n of the coarser mesh (compared with the next finer one)")
        ax.set_ylabel(f"difference of {layer} at T")
        ax.set_title(f"{'standing layer u' if layer == 'u' else 'rolling layer v'}", fontsize=9)
        ax.grid(True, which="major", lw=0.3)
        ax.legend(fontsize=6)
    if studies:
        fig.suptitle(f"{studies[0].scenario}: consecutive-mesh differences at T = "
                     f"{studies[0].time:g}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


# --- mass versus beta (closing remark of Section 7) ---------------------------------------------


@dataclass
class MassStudy:
    """The result of :func:`mass_vs_beta`.

    ``relative[model][k]`` is ``ledger_error(t_end) / (mass(0) + inflow(t_end))`` for
    ``betas[k]``: the matter the scheme created (+) or destroyed (-) over all the matter there
    was or was poured in; ``of_rolling[model][k]`` is the same ledger error over
    ``rolling mass(0) + inflow(t_end)``, the matter that rolled. Both are finite when the table
    starts empty under a source.
    """

    scenario: str
    betas: list[float]
    models: list[str]
    relative: dict[str, list[float]]
    of_rolling: dict[str, list[float]]
    t_end: dict[str, list[float]]

    def table(self) -> str:
        """The relative mass change per beta and model, as a fixed-width text table."""
        width = max(21, *(len(m) for m in self.models))
        lines = [
            f"{self.scenario}: relative change of total mass at the end, corrected for source "
            "input and edge outflow:",
            "(mass(T) - mass(0) - inflow + outflow) / (mass(0) + inflow), and in brackets the "
            "same over (rolling mass(0) + inflow)",
            f"{'beta':>8s}  " + "  ".join(f"{m:>{width}s}" for m in self.models),
        ]
        for k, beta in enumerate(self.betas):
            cells = []
            for m in self.models:
                pct = self.of_rolling[m][k]
                cells.append(f"{self.relative[m][k]:+.3e} ({pct:+.1%})" if math.isfinite(pct)
                             else f"{self.relative[m][k]:+.3e}")
            lines.append(f"{beta:8.4g}  " + "  ".join(f"{c:>{width}s}" for c in cells))
        return "\n".join(lines)

    def records(self) -> list[dict[str, Any]]:
        """One dictionary per (model, beta), for CSV output."""
        return [
            {"scenario": self.scenario, "model": m, "beta": b,
             "relative_mass_change": self.relative[m][k],
             "of_rolling_mass_and_inflow": self.of_rolling[m][k],
             "t_end": self.t_end[m][k]}
            for m in self.models for k, b in enumerate(self.betas)
        ]


def mass_vs_beta(
    scenario: Scenario,
    betas: Sequence[float],
    models: Sequence[str] | None = None,
    on_done: Callable[[int, Scenario, Any], None] | None = None,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
) -> MassStudy:
    """Run ``scenario`` for each ``beta`` and model; report the corrected mass change.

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
    models = _check_models(list(models)) if models is not None else available_models()
    runs = [_variant(scenario, model=m, beta=b) for m in models for b in betas]
    results = run_all(runs, on_done, scheduler=scheduler, workers=workers)
    relative: dict[str, list[float]] = {m: [] for m in models}
    rolling: dict[str, list[float]] = {m: [] for m in models}
    ends: dict[str, list[float]] = {m: [] for m in models}
    grid = scenario.grid
    _, v0 = scenario.initial_state()
    v_mass = grid.integrate(v0)
    for sc, ds in zip(runs, results, strict=True):
        ledger = float(ds["ledger_error"].values[-1])
        m0 = float(ds["mass"].values[0])
        poured = float(ds["inflow"].values[-1])
        relative[sc.model].append(ledger / (m0 + poured) if m0 + poured > 0 else math.nan)
        rolling[sc.model].append(ledger / (v_mass + poured) if v_mass + poured > 0
                                 else math.nan)
        ends[sc.model].append(float(ds["time"].values[-1]))
    return MassStudy(scenario.name, betas, list(models), relative, rolling, ends)


def plot_mass_vs_beta(study: MassStudy, path: str | Path) -> Path:
    """The relative corrected mass change against beta, one line per model."""
    from grainflow.plotting import _agg, save_figure

    plt = _agg()
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9.6, 3.8))
    b = np.asarray(study.betas)
    for c, m in enumerate(study.models):
        rel = np.asarray(study.relative[m], dtype=float)
        size = np.maximum(np.abs(rel), 1e-17)  # exact zeros drawn at the round-off floor
        ax.semilogy(b, size, "-", color=f"C{c}", lw=1.0, label=m)
        gain = rel > 0
        ax.semilogy(b[gain], size[gain], "o", color=f"C{c}", ms=5)
        ax.semilogy(b[~gain], size[~gain], "o", mfc="white", color=f"C{c}", ms=5)
        ax2.plot(b, np.asarray(study.of_rolling[m]) * 100, "-o", ms=4, color=f"C{c}", label=m)
    ax.set_ylabel("|mass change - inflow + outflow| / (initial mass + inflow)\n"
                  "(filled: gained, open: lost)", fontsize=8)
    ax2.set_ylabel("the same, signed, in % of initial rolling mass + inflow", fontsize=8)
    ax2.set_yscale("symlog", linthresh=1.0)  # linear within +-1 %, logarithmic beyond
    ax2.axhline(0.0, color="0.5", lw=0.6)
    for a in (ax, ax2):
        if (b > 0).all() and b.size > 1:
            a.set_xscale("log", base=2)
            a.set_xticks(b, [f"{x:g}" for x in b])
            a.minorticks_off()
        a.set_xlabel("beta")
        a.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"{study.scenario}: mass gained (+) or lost (-) by the scheme at the end",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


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
