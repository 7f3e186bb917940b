"""The tables of docs/2d.md on the ``cone`` example: how round the pile is with 4, 8 and 16
directions, its steepest slope, and its volume against the exact cone.

For each stencil, ``cone`` (``discrete-conservative``, 100 x 100 cells) runs to t = 4 and t =
40; printed are the drop ratio of :func:`grainflow.diagnostics.anisotropy` (largest over
``r >= 0.05``, 32 rays, the median over the radii in brackets, and 8 rays: the axes and the
diagonals), the steepest slope along the 16 directions, and at t = 40 the volume and top of
``u`` and ``max |u - cone|`` in cells, the exact cone being ``alpha`` times the distance from
each node on the table to the nearest node off it. Then the ratio at t = 4 on 50, 100 and 200
cells, for the three stencils and for HK (``--model hk``). Uses only the public API.

    python docs/scripts/cone_table.py            # both tables
    python docs/scripts/cone_table.py --first    # the first only
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np


def run(n: int, t: float, **over: Any) -> Any:
    from grainflow.examples import example_path
    from grainflow.scenarios import Scenario
    from grainflow.simulation import simulate

    sc = Scenario.from_toml(example_path("cone"))
    return simulate(sc.with_overrides({"grid.n": [n, n], "run.t_end": t, "run.save_every": t,
                                       **over}))


def ratios(ds: Any) -> tuple[float, float, float]:
    """``(largest, median, largest over 8 rays)`` of the drop ratio over ``r >= 0.05``."""
    from grainflow.diagnostics import anisotropy

    u, x, y = ds["u"].values[-1], ds["x"].values, ds["y"].values
    r, q = anisotropy(u, x, y, (0.5, 0.5))
    r8, q8 = anisotropy(u, x, y, (0.5, 0.5), angles=8)
    return float(q[r >= 0.05].max()), float(np.median(q[r >= 0.05])), float(q8[r8 >= 0.05].max())


def exact_cone(ds: Any, alpha: float) -> np.ndarray:
    """``alpha`` times the distance from each node on the table to the nearest node off it."""
    x, y = ds["x"].values, ds["y"].values
    on = ds["table"].values.astype(bool)
    xx, yy = np.meshgrid(x, y)
    off = np.column_stack([xx[~on], yy[~on]])
    out = np.zeros(on.shape)
    pts = np.column_stack([xx[on], yy[on]])
    best = np.full(len(pts), np.inf)
    for chunk in np.array_split(off, max(1, len(off) // 500)):
        d = np.hypot(pts[:, None, 0] - chunk[None, :, 0], pts[:, None, 1] - chunk[None, :, 1])
        best = np.minimum(best, d.min(axis=1))
    out[on] = alpha * best
    return out


def first_table() -> None:
    print("| stencil | t = 4: drop ratio, 32 rays (median) | 8 rays | steepest slope "
          "| t = 40: 32 rays | steepest | volume of `u` | top | `max |u - cone|` |")
    print("|---|---|---|---|---|---|---|---|---|")
    names = {4: "4 (`diamond`)", 8: "8", 16: "16 (`cone`)"}
    for d in (4, 8, 16):
        a = run(100, 4.0, **{"model.directions": d})
        b = run(100, 40.0, **{"model.directions": d})
        big, med, r8 = ratios(a)
        big40 = ratios(b)[0]
        u = b["u"].values[-1]
        dx = float(b["x"].values[1] - b["x"].values[0])
        cone = exact_cone(b, 1.0)
        print(f"| {names[d]} | {big:.3f} ({med:.3f}) | {r8:.3f} "
              f"| {float(a['steepest_slope'][-1]):.3f} | {big40:.3f} "
              f"| {float(b['steepest_slope'][-1]):.3f} | {dx * dx * u.sum():.4f} | {u.max():.3f} "
              f"| {np.abs(u - cone).max() / dx:.2g} `dx` |")
    b = run(100, 40.0)
    print(f"exact cone: volume {float(exact_cone(b, 1.0).sum()) * 0.01**2:.4f}, top "
          f"{float(exact_cone(b, 1.0).max()):.3f}")


def second_table() -> None:
    print("| | 50 | 100 | 200 |")
    print("|---|---|---|---|")
    rows: list[tuple[str, dict[str, Any]]] = [
        ("16 directions", {"model.directions": 16}), ("8 directions", {"model.directions": 8}),
        ("4 directions", {"model.directions": 4}), ("HK (no stencil)", {"model.name": "hk"}),
    ]
    for label, over in rows:
        cells = []
        for n in (50, 100, 200):
            big, _, r8 = ratios(run(n, 4.0, **over))
            cells.append(f"{big:.3f} ({r8:.3f})")
        print(f"| {label} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--first", action="store_true", help="the first table only")
    args = ap.parse_args()
    first_table()
    if not args.first:
        print()
        second_table()


if __name__ == "__main__":
    main()
