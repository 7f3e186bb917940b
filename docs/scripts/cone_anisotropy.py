"""How round the ``cone`` example's pile is, radius by radius: the measurements of docs/2d.md
("What the drop ratio measures").

Runs the example ``cone`` (or ``diamond``) on ``n`` cells a side to ``t`` and prints the drop
ratio of :func:`grainflow.diagnostics.anisotropy` (largest over smallest drop from the top over
32 rays at the same distance ``r``): its largest value over ``r >= 0.05`` (the figure of the
tables), where that largest value sits, the ratio at ``r = 0.1`` and ``0.2``, and the drop over
``r`` against the angle from the x axis (0 to 45 degrees) at a few radii. ``--cell-average``
pours the jet as its mean over each cell (4 x 4 points per cell) instead of its value at the
node, to tell the jet's footprint on the lattice apart from the scheme. Uses only the public API.

    python docs/scripts/cone_anisotropy.py --n 50,100,200 --t 4
    python docs/scripts/cone_anisotropy.py --n 100 --t 40
    python docs/scripts/cone_anisotropy.py --n 100 --t 4 --cell-average
"""

from __future__ import annotations

import argparse

import numpy as np

JET = "maximum(0, 1 - ((x - 0.5{a})**2 + (y - 0.5{b})**2)/0.0005)"


def cell_average(n: int, points: int = 4) -> str:
    """The jet ``20*max(0, 1 - r^2/0.0005)`` as its mean over each cell, ``points``^2 points."""
    dx = 1.0 / n
    offs = [(-0.5 + (j + 0.5) / points) * dx for j in range(points)]
    terms = [JET.format(a=f" + {a!r}", b=f" + {b!r}") for a in offs for b in offs]
    return f"20/{points * points}*(" + " + ".join(terms) + ")"


def measure(example: str, n: int, t: float, average: bool) -> None:
    from grainflow.diagnostics import _bilinear, anisotropy
    from grainflow.examples import example_path
    from grainflow.scenarios import Scenario
    from grainflow.simulation import simulate

    over: dict[str, object] = {"grid.n": [n, n], "run.t_end": t, "run.save_every": t}
    if average:
        over["source.f"] = cell_average(n)
    ds = simulate(Scenario.from_toml(example_path(example)).with_overrides(over))
    u, x, y = ds["u"].values[-1], ds["x"].values, ds["y"].values
    r, q = anisotropy(u, x, y, (0.5, 0.5))
    keep = r >= 0.05
    at = {s: float(q[np.isclose(r, s)][0]) for s in (0.1, 0.2)}
    print(f"{example} n={n} t={t:g}{' cell-average' if average else ''}: ratio "
          f"{q[keep].max():.4f} at r={r[keep][q[keep].argmax()]:.3f}; r=0.1 {at[0.1]:.4f}, "
          f"r=0.2 {at[0.2]:.4f}; steepest slope {float(ds['steepest_slope'][-1]):.4f}, top "
          f"{u.max():.4f}, poured {float(ds['inflow'][-1]):.4f}")
    dx = float(x[1] - x[0])
    top = float(_bilinear(u, float(x[0]), float(y[0]), dx, np.array([0.5]), np.array([0.5]))[0])
    theta = np.radians(np.arange(0.0, 45.1, 5.0))
    print("  angle (deg)  " + " ".join(f"{np.degrees(a):5.0f}" for a in theta))
    for rad in (0.05, 0.1, 0.2):
        h = _bilinear(u, float(x[0]), float(y[0]), dx, 0.5 + rad * np.cos(theta),
                      0.5 + rad * np.sin(theta))
        print(f"  drop/r, r={rad:.2f} " + " ".join(f"{(top - v) / rad:5.3f}" for v in h))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--example", default="cone")
    ap.add_argument("--n", default="100", help="cells a side, comma-separated")
    ap.add_argument("--t", type=float, default=4.0)
    ap.add_argument("--cell-average", action="store_true")
    args = ap.parse_args()
    for n in (int(s) for s in args.n.split(",")):
        measure(args.example, n, args.t, args.cell_average)


if __name__ == "__main__":
    main()
