"""The commands of the studies: ``grainflow convergence`` and ``grainflow study``
(:mod:`grainflow.many.studies`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from grainflow.cli.common import (
    check_folder,
    exit_code,
    fail,
    load_scenario,
    parse_set,
    study_options,
)

__all__ = ["convergence", "study"]


def parse_numbers(text: str, option: str, kind: type = float) -> list[Any]:
    """``"50,100,200"`` as a list of numbers; one line and exit 2 if it is not one."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        values = [kind(t) for t in items]
    except ValueError:
        what = "integers" if kind is int else "numbers"
        fail(f"{option} {text!r}: give comma-separated {what}, e.g. {option} "
              + ("50,100,200" if kind is int else "0.25,0.5,1"))
    if not values:
        fail(f"{option}: give at least one value")
    return values


def study_progress(quiet: bool) -> Any:
    def done(k: int, sc: Any, ds: Any) -> None:
        if not quiet:
            click.echo(f"  {sc.model} n={sc.grid.n} beta={sc.params.beta:g} cfl={sc.run.cfl:g}: "
                       f"{ds.attrs['status']}"
                       f" at t={float(ds['time'].values[-1]):.6g}, {ds.attrs['steps']} steps,"
                       f" {ds.attrs['wall_seconds']:.2f} s", err=True)
    return done


def run_study(fn: Any, *args: Any, **kwargs: Any) -> Any:
    from grainflow.errors import ScenarioError, SimulationError

    try:
        return fn(*args, **kwargs)
    except ScenarioError as exc:
        fail(str(exc))
    except SimulationError as exc:
        fail(str(exc), code=exit_code(exc))


@click.command()
@click.argument("scenario")
@click.option("--n", "ns", default=None, metavar="N1,N2,...",
              help="Meshes (numbers of intervals), increasing; doubling gives log2 rates "
                   "[default: 50,100,200,400,800; with --cfl, the one mesh of that series, "
                   "default the scenario's].")
@click.option("--cfl", "cfls", default=None, metavar="C1,C2,...",
              help="A series in the time step instead: decreasing [run] cfl values on one "
                   "mesh, e.g. 0.9,0.45,0.225.")
@click.option("--reference", type=float, metavar="N|CFL",
              help="Compare every member with this finer mesh n (or smaller cfl) as well "
                   "(default: the finest member of the series).")
@click.option("--model", "-m", "models_", metavar="M[,M2...]",
              help="Model(s) to study (default: the scenario's); 'all' for every registered "
                   "one of discrete, discrete-conservative, hk, modified.")
@click.option("--at", "at", type=float, help="Compare at this time T (default: t_end).")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder for the CSV table and the figure.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set model.beta=2 (repeatable).")
@study_options
def convergence(scenario: str, ns: str | None, cfls: str | None, reference: float | None,
                models_: str | None, at: float | None, out: Path, sets: tuple[str, ...],
                quiet: bool, scheduler: str | None, workers: int | None) -> None:
    """Convergence (Section 6): run SCENARIO on a series of meshes (or of steps) and compare.

    Prints, and writes to OUT/convergence-NAME.csv, the sup-norm and L1 differences of u and
    v at time T between consecutive members of the series (the finer interpolated to the
    coarser) and against the reference (the finest member, or --reference), with the
    observed rates; OUT/convergence-NAME.png plots them. With --cfl the series is in the time
    step on one mesh (OUT/convergence-NAME-cfl.csv, .png).
    """
    from grainflow.many import studies
    from grainflow.viz.studies import plot_convergence

    meshes = parse_numbers(ns, "--n", int) if ns is not None else None
    steps = parse_numbers(cfls, "--cfl", float) if cfls is not None else None
    if steps is None and meshes is None:
        meshes = [50, 100, 200, 400, 800]
    sc = load_scenario(scenario, parse_set(sets))
    if models_ == "all":
        names = studies.available_models()
    else:
        names = [m.strip() for m in (models_ or sc.model).split(",") if m.strip()]
    if getattr(sc.grid, "ndim", 1) != 1:
        fail(f"{sc.origin}: the convergence study is for 1-D scenarios; this table is "
              f"{sc.grid.ndim}-D")
    check_folder(out, f"--out {out}")
    results = []
    for m in names:
        st = run_study(studies.convergence, sc, meshes, model=m, at=at, reference=reference,
                        cfls=steps, on_done=study_progress(quiet), scheduler=scheduler,
                        workers=workers)
        click.echo(st.table())
        results.append(st)
    stem = f"convergence-{sc.name}" + ("-cfl" if steps is not None else "")
    csv_path = studies.write_csv([r for st in results for r in st.records()], out / f"{stem}.csv")
    fig = plot_convergence(results, out / f"{stem}.png")
    click.echo(f"wrote {csv_path}")
    click.echo(f"wrote {fig}")


@click.group()
def study() -> None:
    """Studies of the paper's claims that take many runs."""


@study.command("mass-vs-beta")
@click.argument("scenario")
@click.option("--beta", "betas", default="0.25,0.5,1,2,4", show_default=True,
              metavar="B1,B2,...", help="Values of beta.")
@click.option("--models", "-m", "models_", metavar="A,B,...",
              help="Models to compare (default: the registered ones of discrete, "
                   "discrete-conservative, hk, modified).")
@click.option("--n", "ns", default=None, metavar="N1,N2,...",
              help="Meshes to run every beta on, e.g. 100,200,400,800: does the mass defect "
                   "vanish as dx -> 0? (default: the scenario's mesh).")
@click.option("--out", "-o", type=click.Path(path_type=Path), default=Path("."),
              show_default=True, help="Output folder for the CSV table and the figure.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set run.t_end=2 (repeatable).")
@study_options
def mass_vs_beta(scenario: str, betas: str, models_: str | None, ns: str | None, out: Path,
                 sets: tuple[str, ...], quiet: bool, scheduler: str | None,
                 workers: int | None) -> None:
    """Mass versus beta (closing remark of Section 7): the corrected mass change per model.

    For each mesh and beta, prints and writes to OUT/mass-vs-beta-NAME.csv (with a column n)
    the relative change of the total mass at the end, corrected for source input and edge
    outflow; plots it in OUT/mass-vs-beta-NAME.png.
    """
    from grainflow.many import studies
    from grainflow.viz.studies import plot_mass_vs_beta

    values = parse_numbers(betas, "--beta", float)
    meshes = parse_numbers(ns, "--n", int) if ns is not None else None
    sc = load_scenario(scenario, parse_set(sets))
    names = [m.strip() for m in models_.split(",")] if models_ else None
    if getattr(sc.grid, "ndim", 1) != 1:
        fail(f"{sc.origin}: the mass-vs-beta study is for 1-D scenarios; this table is "
              f"{sc.grid.ndim}-D")
    check_folder(out, f"--out {out}")
    st = run_study(studies.mass_vs_beta, sc, values, names, on_done=study_progress(quiet),
                    ns=meshes, scheduler=scheduler, workers=workers)
    click.echo(st.table())
    stem = f"mass-vs-beta-{sc.name}"
    csv_path = studies.write_csv(st.records(), out / f"{stem}.csv")
    fig = plot_mass_vs_beta(st, out / f"{stem}.png")
    click.echo(f"wrote {csv_path}")
    click.echo(f"wrote {fig}")
