"""Cost per step of the 2-D continuum models (docs/2d.md, "Cost"): one tendency, one stable step
and a whole step of the stepper on a 257 x 257 round table, one thread. Public API only.

    python docs/scripts/continuum2d_cost.py
"""

from __future__ import annotations

import time

import numpy as np


def main() -> None:
    from grainflow import threads
    from grainflow.models import MODELS
    from grainflow.run.simulation import simulate
    from grainflow.scenarios import Scenario

    disk = "((x - 0.5)**2 + (y - 0.5)**2 < 0.48**2)"
    for model in ("hk", "modified"):
        sc = Scenario.from_dict({
            "model": {"name": model},
            "grid": {"length": [1.0, 1.0], "n": [256, 256], "table": disk},
            "initial": {"u": "0.3*maximum(0, 0.48 - sqrt((x - 0.5)**2 + (y - 0.5)**2))",
                        "v": f"0.01*{disk}"},
            "source": {"f": "1.0"},
            "run": {"t_end": 100.0, "save_every": 100.0, "max_steps": 300},
        })
        m = MODELS[model](sc.params, sc.grid)
        u, v = sc.initial_state()
        f, du, dv = np.ones_like(u), np.empty_like(u), np.empty_like(u)
        with threads.using(1):
            m.tendency(u, v, f, du, dv)
            m.stable_step(u, v)
            simulate(sc.with_overrides({"run.max_steps": 5}))
            start = time.perf_counter()
            for _ in range(200):
                m.tendency(u, v, f, du, dv)
            mid = time.perf_counter()
            for _ in range(200):
                m.stable_step(u, v)
            end = time.perf_counter()
            ds = simulate(sc)
            whole = (time.perf_counter() - end) / ds.attrs["steps"]
        print(f"{model}: tendency {(mid - start) / 0.2:.2f} ms, stable step "
              f"{(end - mid) / 0.2:.2f} ms, whole step {whole * 1e3:.2f} ms "
              f"(257 x 257, one thread)")


if __name__ == "__main__":
    main()
