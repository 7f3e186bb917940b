"""The stationary pile under a constant source on [0, 1]: the measurements of docs/continuum.md.

Runs ``stationary-pile`` (``f = 1``, ``alpha = beta = gamma = 1`` unless overridden) with one
model on a series of meshes and prints, per mesh, the errors against the exact stationary state
``u* = alpha*min(x, L - x)``, ``v* = f*|x - L/2|/(alpha*beta)`` on the interior nodes, the order
of ``max|v - v*|`` between consecutive meshes, and the outflow over the inflow in the last two
saved intervals. Uses only the public API.

    python docs/scripts/stationary_pile.py modified --n 20,40,80,160,320,21,41 --t-end 24
    python docs/scripts/stationary_pile.py modified --t-end 8 --cfl 0.45
    python docs/scripts/stationary_pile.py modified --n 100 --t-end 40 --set source.f=0.5 \\
        --set model.beta=2
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from grainflow.cli import load_scenario
    from grainflow.run.simulation import simulate

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model")
    parser.add_argument("--n", default="20,40,80,160,320")
    parser.add_argument("--t-end", type=float, default=8.0)
    parser.add_argument("--cfl", type=float, default=None)
    parser.add_argument("--set", action="append", default=[], dest="sets")
    args = parser.parse_args()
    extra: dict[str, object] = {}
    for item in args.sets:
        key, value = item.split("=", 1)
        extra[key] = float(value) if key.startswith("model.") else value
    previous = None
    for n in (int(s) for s in args.n.split(",")):
        overrides = {"model.name": args.model, "grid.n": n, "run.t_end": args.t_end,
                     "run.save_every": args.t_end / 8, **extra}
        if args.cfl is not None:
            overrides["run.cfl"] = args.cfl
        sc = load_scenario("stationary-pile", overrides)
        ds = simulate(sc)
        p, x = sc.params, ds["x"].values
        f = float(sc.data["source"]["f"])  # a constant source
        u, v = ds["u"].values[-1], ds["v"].values[-1]
        ev = float(np.abs(v - f * np.abs(x - 0.5) / (p.alpha * p.beta))[1:-1].max())
        eu = float(np.abs(u - p.alpha * np.minimum(x, 1 - x)).max())
        inflow, outflow = ds["inflow"].values, ds["outflow"].values
        rate = (outflow[-1] - outflow[-3]) / (inflow[-1] - inflow[-3])
        order = "" if previous is None else f" order {np.log2(previous / ev):.2f}"
        previous = ev
        print(f"{args.model} n={n} t={args.t_end:g}: max|v-v*|={ev:.3e}{order} "
              f"max|u-u*|={eu:.2e} out/in(last two intervals)={rate:.5f} "
              f"outflow={outflow[-1]:.4g} inflow={inflow[-1]:.4g} "
              f"ledger={float(ds['ledger_error'].values[-1]):.4g} "
              f"v ridge={v[n // 2]:.3g} max v={v.max():.4g}")


if __name__ == "__main__":
    main()
