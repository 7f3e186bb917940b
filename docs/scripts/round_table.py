"""HK and the modified model on a round table under a constant source: the measurements of
docs/2d.md ("The rolling layer on a round table").

Runs ``MODEL`` on the disk of radius 0.48 at the centre of the unit square, ``f = 1`` from an
empty table, and compares the rolling layer with the exact stationary one, ``v* = f*r/(k*alpha*
beta)`` (``k = 2`` for HK, 1 for the modified model), on the nodes with 0.1 < r < 0.4: on the
grid axes, in rings two cells wide (ring mean of v over ring mean of v*), and pointwise. Uses
only the public API, so the same file measures any version of grainflow.

    python docs/scripts/round_table.py hk --n 50,100,200 --t-end 8
    python docs/scripts/round_table.py hk --n 100 --cfl 0.45
    python docs/scripts/round_table.py hk --n 100 --radius 0.475
    python docs/scripts/round_table.py hk --n 100 --mask              # a mask file's edge
    python docs/scripts/round_table.py hk --n 100 --save before.nc   # keep the result
    python docs/scripts/round_table.py --figure docs/figures/hk-round-table.png \\
        --before before.nc --after after.nc
"""

from __future__ import annotations

import argparse
import itertools
import time
from typing import Any

import numpy as np

RADIUS = 0.48


def run(model: str, n: int, t_end: float, cfl: float | None, mask: bool = False) -> Any:
    """``model`` on the round table from an empty one under ``f = 1`` until ``t_end``; with
    ``mask`` the table is read from a ``.npy`` mask of the same disk instead of an expression."""
    import tempfile
    from pathlib import Path

    from grainflow.run.simulation import simulate
    from grainflow.scenarios import Scenario

    table = f"(x - 0.5)**2 + (y - 0.5)**2 < {RADIUS}**2"
    if mask:
        x = np.linspace(0.0, 1.0, n + 1)
        xx, yy = np.meshgrid(x, x)
        table = str(Path(tempfile.mkdtemp()) / "disk.npy")
        np.save(table, ((xx - 0.5) ** 2 + (yy - 0.5) ** 2 < RADIUS**2).astype(float))
    data: dict[str, Any] = {
        "model": {"name": model},
        "grid": {"length": [1.0, 1.0], "n": [n, n], "table": table},
        "initial": {"u": "0", "v": "0"},
        "source": {"f": "1.0"},
        "run": {"t_end": t_end, "save_every": t_end / 4},
    }
    if cfl is not None:
        data["run"]["cfl"] = cfl
    return simulate(Scenario.from_dict(data))


def fields(ds: Any) -> tuple[np.ndarray, ...]:
    x, y = np.meshgrid(ds["x"].values, ds["y"].values)
    r = np.hypot(x - 0.5, y - 0.5)
    share = 2.0 if ds.attrs["model"] == "hk" else 1.0
    v_exact = r / (share * ds.attrs["alpha"] * ds.attrs["beta"])
    u_exact = ds.attrs["alpha"] * np.maximum(RADIUS - r, 0.0)
    return x, y, r, u_exact, v_exact


def measure(ds: Any) -> dict[str, float]:
    x, y, r, u_exact, v_exact = fields(ds)
    dx = float(ds.attrs["dx"])
    u, v = ds["u"].values[-1], ds["v"].values[-1]
    inside = r < RADIUS
    on = inside & (r > 0.1) & (r < 0.4)
    axes = on & ((np.abs(x - 0.5) < 1e-12) | (np.abs(y - 0.5) < 1e-12))
    bounds = np.arange(0.1, 0.4 + 1e-12, 2 * dx)
    rings = [v[on & (r >= a) & (r < b)].mean() / v_exact[on & (r >= a) & (r < b)].mean()
             for a, b in itertools.pairwise(bounds)]
    ratio = v[on] / v_exact[on]
    return {
        "axes_min": float((v / np.where(axes, v_exact, 1.0))[axes].min()),
        "axes_max": float((v / np.where(axes, v_exact, 1.0))[axes].max()),
        "rings_min": float(min(rings)), "rings_max": float(max(rings)),
        "nodes_min": float(ratio.min()), "nodes_max": float(ratio.max()),
        "mean_abs_v_err": float(np.abs(v - v_exact)[on].mean()),
        "u_err_max_dx": float(np.abs(u - u_exact)[inside].max() / dx),
        "u_err_mean_dx": float(np.abs(u - u_exact)[inside].mean() / dx),
        "out_over_in": float((ds["outflow"].values[-1] - ds["outflow"].values[-2])
                             / (ds["inflow"].values[-1] - ds["inflow"].values[-2])),
        "steps": float(ds.attrs["steps"]),
    }


def figure(before: Any, after: Any, path: str,
           labels: tuple[str, str] = ("before", "after")) -> None:
    """The standing layer's error and the rolling layer over the exact one, ``before`` (top)
    and ``after`` (bottom), each row titled by its label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(9.2, 8.4), constrained_layout=True)
    for row, (label, ds) in enumerate(zip(labels, (before, after), strict=True)):
        _, _, r, u_exact, v_exact = fields(ds)
        dx = float(ds.attrs["dx"])
        u, v = ds["u"].values[-1], ds["v"].values[-1]
        inside = r < RADIUS
        extent = (0.0, 1.0, 0.0, 1.0)
        a = axs[row, 0].imshow(np.where(inside, (u - u_exact) / dx, np.nan), origin="lower",
                               extent=extent, cmap="RdBu_r", vmin=-1.5, vmax=1.5)
        axs[row, 0].set_title(f"{label}: (u - u*)/dx")
        fig.colorbar(a, ax=axs[row, 0], shrink=0.85)
        b = axs[row, 1].imshow(np.where(inside & (r > 2 * dx), v / np.where(r > 0, v_exact, 1),
                                        np.nan),
                               origin="lower", extent=extent, cmap="RdBu_r", vmin=0.4, vmax=1.6)
        axs[row, 1].set_title(f"{label}: v / v*,  v* = f r/(2 alpha beta)")
        fig.colorbar(b, ax=axs[row, 1], shrink=0.85)
        for ax in axs[row]:
            ax.set_xlabel("x")
            ax.set_ylabel("y")
    t = float(after["time"].values[-1])
    n = round(1.0 / float(after.attrs["dx"]))
    fig.suptitle(f"hk on a round table (radius {RADIUS}), f = 1, n = {n}, t = {t:g}")
    fig.savefig(path, dpi=90)


def main() -> None:
    global RADIUS
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", nargs="?", default="hk")
    parser.add_argument("--n", default="100")
    parser.add_argument("--t-end", type=float, default=8.0)
    parser.add_argument("--cfl", type=float, default=None)
    parser.add_argument("--radius", type=float, default=RADIUS)
    parser.add_argument("--mask", action="store_true",
                        help="read the table from a .npy mask (its edge at the sink nodes)")
    parser.add_argument("--save", default=None, help="write the (last) result to this .nc")
    parser.add_argument("--figure", default=None)
    parser.add_argument("--before", default=None)
    parser.add_argument("--after", default=None)
    args = parser.parse_args()
    RADIUS = args.radius
    if args.figure:
        import xarray as xr

        figure(xr.open_dataset(args.before), xr.open_dataset(args.after), args.figure)
        return
    for n in (int(s) for s in args.n.split(",")):
        start = time.perf_counter()
        ds = run(args.model, n, args.t_end, args.cfl, args.mask)
        m = measure(ds)
        print(f"{args.model} n={n} t={args.t_end:g} cfl={args.cfl or 0.9:g}: "
              + " ".join(f"{k}={val:.4g}" for k, val in m.items())
              + f" wall={time.perf_counter() - start:.1f}s")
        if args.save:
            ds.to_netcdf(args.save)


if __name__ == "__main__":
    main()
