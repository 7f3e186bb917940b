"""Draw every figure of docs/figures again with the code of today.

    python docs/make_figures.py                 # all of them (a few minutes)
    python docs/make_figures.py crater wall     # only the jobs named
    python docs/make_figures.py --list          # the jobs and the figures each makes
    python docs/make_figures.py --keep results  # keep the results, figures and logs

Each job runs the command-line commands docs/paper.md and docs/2d.md give for its figures
(in this process, through ``grainflow.cli.main``), in a folder of its own, and copies the
figures into docs/figures, reduced to an adaptive palette of 256 colours where that changes no
colour visibly (to keep the repository small; maps keep their full colour). The jobs and what
they make:

========================  ===============================================================
job                       figures
========================  ===============================================================
example-7.1               example-7.1-profiles, -discrete-paper, -discrete-conservative-paper,
                          -growth
example-7.2               example-7.2-discrete-paper, -discrete-conservative-paper, -growth
convergence               convergence-example-7.1, convergence-example-7.2
mass-vs-beta              mass-vs-beta-example-7.1, mass-vs-beta-pile
geysers                   geyser-cavity-compare, geyser-ledge-compare
corner                    corner-compare, corner-growth
diamond, cone             diamond, diamond-sections; cone, cone-sections
crater, wall, pyramid     crater, wall, pyramid
round-table               hk-round-table
========================  ===============================================================

``round-table`` (``hk-round-table.png``) runs HK on a round table whose edge is given two
ways, by an expression and by a mask file (docs/2d.md).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

FIGURES = Path(__file__).resolve().parent / "figures"

#: ``(job, commands, {figure written: name in docs/figures})``; a command is a list of
#: ``grainflow`` arguments, or a function of the job's folder.
Command = list[str] | Callable[[Path], None]
JOBS: list[tuple[str, list[Command], dict[str, str]]] = []


def _sections(name: str) -> Callable[[Path], None]:
    """``u`` along the axes and the diagonals of ``name`` run to t = 12 (docs/paper.md)."""

    def make(folder: Path) -> None:
        from grainflow.examples import example_path
        from grainflow.run.simulation import simulate
        from grainflow.scenarios import Scenario
        from grainflow.viz.maps import plot_sections

        sc = Scenario.from_toml(example_path(name)).with_overrides({"run.t_end": 12.0})
        plot_sections(simulate(sc), folder / f"{name}-sections.png", centre=(0.5, 0.5),
                      title=name)

    return make


def _round_table(folder: Path) -> None:
    """HK on a round table at n = 100, t = 8 (docs/2d.md): the table as an expression (its
    edge where the expression turns false) against the same disk read from a mask file (its
    edge at the first nodes off the table), with ``docs/scripts/round_table.py``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "round_table", Path(__file__).resolve().parent / "scripts" / "round_table.py")
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    mask = script.run("hk", 100, 8.0, None, mask=True)
    expression = script.run("hk", 100, 8.0, None)
    script.figure(mask, expression, str(folder / "hk-round-table.png"),
                  labels=("mask file", "expression"))


def _job(name: str, commands: list[Command], figures: dict[str, str] | list[str]) -> None:
    if isinstance(figures, list):
        figures = {f: f for f in figures}
    JOBS.append((name, commands, figures))


def _examples() -> None:
    models = "discrete,discrete-conservative"
    for ex in ("example-7.1", "example-7.2"):
        figures = {f"{ex}-{m}-paper.png": f"{ex}-{m}-paper.png" for m in models.split(",")}
        figures[f"{ex}-growth.png"] = f"{ex}-growth.png"
        if ex == "example-7.1":
            figures[f"{ex}.png"] = f"{ex}-profiles.png"
        _job(ex, [["example", ex, "--model", models, "--out", "{out}"]], figures)
    _job("convergence", [
        ["convergence", ex, "--n", "50,100,200,400,800", "--reference", "1600", "--model",
         "all", "--out", "{out}"] for ex in ("example-7.1", "example-7.2")
    ], ["convergence-example-7.1.png", "convergence-example-7.2.png"])
    _job("mass-vs-beta", [
        ["study", "mass-vs-beta", "example-7.1", "--n", "100,200,400,800", "--out", "{out}"],
        ["study", "mass-vs-beta", "pile", "--n", "100,200,400,800", "--models", models,
         "--out", "{out}"],
    ], ["mass-vs-beta-example-7.1.png", "mass-vs-beta-pile.png"])
    all_models = "hk,modified,discrete,discrete-conservative"
    _job("geysers", [
        ["compare", g, "--models", all_models, "--out", "{out}"]
        for g in ("geyser-cavity", "geyser-ledge")
    ], ["geyser-cavity-compare.png", "geyser-ledge-compare.png"])
    _job("corner", [
        ["compare", "corner", "--models", all_models, "--out", "{out}"],
        ["example", "corner", "--model", all_models, "--out", "{out}", "--overwrite"],
    ], ["corner-compare.png", "corner-growth.png"])
    for name in ("diamond", "cone"):
        _job(name, [["run", name, "--plot", f"{{out}}/{name}.png"], _sections(name)],
             [f"{name}.png", f"{name}-sections.png"])
    _job("crater", [["example", "crater", "--out", "{out}"]], ["crater.png"])
    for name in ("wall", "pyramid"):
        _job(name, [["run", name, "--plot", f"{{out}}/{name}.png"]], [f"{name}.png"])
    _job("round-table", [_round_table], ["hk-round-table.png"])


_examples()


#: The largest change of a colour channel (of 255) the palette may make; beyond it (a map
#: whose colour scale needs more than 256 colours) the figure is kept in full colour.
PALETTE_ERROR = 8


def _reduced(source: Path, target: Path) -> None:
    """``source`` written to ``target`` with an adaptive palette of 256 colours when that
    changes no pixel by more than :data:`PALETTE_ERROR`, else in full colour."""
    import numpy as np
    from PIL import Image

    with Image.open(source) as im:
        rgb = im.convert("RGB")
        reduced = rgb.quantize(colors=256, method=Image.Quantize.MAXCOVERAGE,
                               dither=Image.Dither.NONE)
        error = np.abs(np.asarray(rgb, dtype=int) - np.asarray(reduced.convert("RGB"),
                                                               dtype=int)).max()
        (reduced if error <= PALETTE_ERROR else rgb).save(target, optimize=True)


def run_job(name: str, commands: list[Command], figures: dict[str, str], folder: Path
            ) -> list[Path]:
    """Run one job's commands in ``folder`` and copy its figures into docs/figures."""
    import contextlib

    from grainflow.cli import main

    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "log.txt", "w") as log, contextlib.redirect_stdout(log):
        for command in commands:
            if callable(command):
                command(folder)
                continue
            args = [a.replace("{out}", str(folder)) for a in command] + ["-q"]
            print("grainflow", " ".join(args), flush=True)
            try:
                main.main(args, prog_name="grainflow", standalone_mode=False)
            except SystemExit as exc:  # click's exit after a successful command
                if exc.code not in (0, None):
                    raise
    written = []
    for made, kept in figures.items():
        target = FIGURES / kept
        _reduced(folder / made, target)
        written.append(target)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("jobs", nargs="*", help="jobs to run (default: all)")
    parser.add_argument("--list", action="store_true", help="list the jobs and stop")
    parser.add_argument("--keep", type=Path, help="keep each job's results in this folder")
    args = parser.parse_args(argv)
    names = [j[0] for j in JOBS]
    if args.list:
        for name, _commands, figures in JOBS:
            print(f"{name}: {', '.join(figures.values())}")
        return 0
    unknown = [j for j in args.jobs if j not in names]
    if unknown:
        parser.error(f"unknown job(s) {', '.join(unknown)} (jobs: {', '.join(names)})")
    root = args.keep or Path(tempfile.mkdtemp(prefix="grainflow-figures-"))
    start = time.perf_counter()
    try:
        for name, commands, figures in JOBS:
            if args.jobs and name not in args.jobs:
                continue
            t0 = time.perf_counter()
            written = run_job(name, commands, figures, root / name)
            print(f"{name}: {', '.join(p.name for p in written)} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    print(f"all in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
