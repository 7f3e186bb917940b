"""Whole runs whose arrays are kept bit for bit (``tests/data/baselines.npz``).

A change that is meant to make the code faster or tidier must not change a single bit of what
a run computes. :data:`CASES` are small runs of every shipped example with every model it
accepts (1-D examples with all five, 2-D ones with the four that run in 2-D), with and without a
source (one that depends on time too), with 4, 8 and 16 directions and both 2-D exchange slopes;
``python tests/baselines.py`` records their frames (``--missing``: only the cases the archive
does not hold yet, as for a new example), and ``tests/test_baselines.py`` runs them
again and compares. Record them again only when a change is meant to change results, and say
so in its commit.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

DATA = Path(__file__).parent / "data" / "baselines.npz"

_1D = {"grid.n": 50}
_2D = {"grid.n": [20, 20]}

#: ``(example, overrides)`` of every recorded run.
CASES: list[tuple[str, dict[str, Any]]] = [
    *[("example-7.1", {**_1D, "model.name": m})
      for m in ("discrete", "discrete-conservative", "hk", "modified", "bcre")],
    *[("conveyor", {**_1D, "run.t_end": 2.0, "model.name": m})
      for m in ("discrete", "discrete-conservative", "hk", "modified")],
    ("geyser-cavity", {**_1D, "model.name": "discrete-conservative"}),
    *[("crater", {**_2D, "run.t_end": 1.5, "model.name": m})
      for m in ("discrete", "discrete-conservative", "hk", "modified")],
    *[("cone", {**_2D, "run.t_end": 1.0, "model.name": m})
      for m in ("discrete", "discrete-conservative")],
    ("diamond", {**_2D, "run.t_end": 1.0}),
    ("wall", {**_2D, "run.t_end": 1.0}),
]

#: The shipped examples by dimension; every one runs with every model it accepts.
EXAMPLES_1D = ("cavity-fill", "conveyor", "corner", "example-7.1", "example-7.2",
               "geyser-cavity", "geyser-ledge", "pile", "stationary-pile")
EXAMPLES_2D = ("cone", "crater", "diamond", "pyramid", "wall")
#: The examples whose grid is a raster's (``[grid] from``): run on their own grid, shorter.
EXAMPLES_RASTER = ("stockpile",)
MODELS_1D = ("discrete", "discrete-conservative", "hk", "modified", "bcre")
MODELS_2D = ("discrete", "discrete-conservative", "hk", "modified")

CASES += [
    *[(ex, {**_1D, "run.t_end": 1.0, "model.name": m}) for ex in EXAMPLES_1D for m in MODELS_1D],
    *[(ex, {**_2D, "run.t_end": 1.0, "model.name": m}) for ex in EXAMPLES_2D for m in MODELS_2D],
    *[(ex, {"run.t_end": 600.0, "model.name": m}) for ex in EXAMPLES_RASTER for m in MODELS_2D],
    # the 2-D options a model accepts: the 8-direction stencil, the axis exchange slope
    *[("cone", {**_2D, "run.t_end": 1.0, "model.name": m, "model.directions": 8})
      for m in ("discrete", "discrete-conservative")],
    *[("crater", {**_2D, "run.t_end": 1.0, "model.name": m, "model.gradient": "axis"})
      for m in ("hk", "modified")],
]


def _unique(cases: list[tuple[str, dict[str, Any]]]) -> list[tuple[str, dict[str, Any]]]:
    seen: dict[str, tuple[str, dict[str, Any]]] = {}
    for case in cases:
        seen.setdefault(key(*case), case)
    return list(seen.values())


_FIELDS = ("u", "v", "mass", "inflow", "outflow", "max_slope", "steps")


def key(example: str, overrides: dict[str, Any]) -> str:
    """The name of a case in the archive."""
    parts = [example] + [f"{k}={v}" for k, v in sorted(overrides.items()) if k != "grid.n"]
    return "|".join(parts)


def run_case(example: str, overrides: dict[str, Any]) -> dict[str, np.ndarray]:
    """The recorded arrays of one case: the frames, the ledger, the step counts."""
    from grainflow.examples import example_path
    from grainflow.run.simulation import simulate
    from grainflow.scenarios import Scenario

    sc = Scenario.from_toml(example_path(example)).with_overrides(overrides)
    ds = simulate(sc)
    out = {name: np.asarray(ds[name].values) for name in _FIELDS}
    out["time"] = np.asarray(ds["time"].values)
    out["rejected"] = np.asarray(int(ds.attrs["rejected_steps"]))
    return out


CASES = _unique(CASES)


def record(missing_only: bool = False) -> None:
    """Run every case (``missing_only``: only those the archive does not hold yet, keeping
    the others as recorded) and write the archive."""
    arrays: dict[str, np.ndarray] = {}
    if missing_only and DATA.exists():
        with np.load(DATA) as old:
            arrays = {name: old[name] for name in old.files}
    for example, overrides in CASES:
        if f"{key(example, overrides)}/u" in arrays:
            continue
        for name, value in run_case(example, overrides).items():
            arrays[f"{key(example, overrides)}/{name}"] = value
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1e6:.2f} MB, {len(CASES)} runs)")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))
    record(missing_only="--missing" in sys.argv[1:])
