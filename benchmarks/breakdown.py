"""Where the time of a whole 2-D run goes: each part of one step, timed alone, beside the step
of the compiled loop, of ``simulate()`` and of the fused C loop, in one run on one thread.

Run from the repository root::

    python benchmarks/breakdown.py            # 1023^2, one thread
    python benchmarks/breakdown.py --n 511
    python benchmarks/breakdown.py --line     # 1-D hk, N = 1024, in microseconds, beside py-pde

Every figure is the best of a few repeats, in milliseconds per step; the parts are the
kernels the compiled loop calls (:mod:`grainflow.kernels.loop`), on the pile of ``run.py``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def best_ms(fn: Callable[[], Any], repeats: int = 5) -> float:
    fn()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1023, help="intervals per side")
    parser.add_argument("--steps", type=int, default=60, help="steps of the whole-run timings")
    parser.add_argument("--line", action="store_true",
                        help="1-D hk at N = 1024 instead (microseconds a step, beside py-pde)")
    args = parser.parse_args(argv)
    if args.line:
        return line_hk(1024, 20000)

    import reference2d as ref
    from run import KernelCase, pile_2d

    from grainflow import threads

    n, steps = args.n, args.steps
    print(f"one step of a {n}^2 pile, one thread, ms (best of 5)")
    with threads.using(1):
        case = KernelCase(pile_2d(n, "discrete"))
        u, v, f = case.u, case.v, case.f
        un, vn, info = np.empty_like(u), np.empty_like(v), np.zeros(7)
        build = Path(tempfile.mkdtemp(prefix="grainflow-bench-"))
        try:
            c_step = ref.CStep.build(False, "-O3", build)
        finally:
            shutil.rmtree(build, ignore_errors=True)
        work = c_step.work(n, 1)
        args_c = (f, case.dt, case.grid.dx, 1.0, 1.0, 1.0, case.max_bound, case.tol)
        c_ms = best_ms(lambda: c_step(u, v, *args_c, un, vn, info, 1, work))
        print(f"  {'C loop: fused step + check (the yardstick)':<52} {c_ms:8.2f}")
        for model in ("discrete", "discrete-conservative"):
            one_model(model, n, steps, case, c_ms)
    return 0


def one_model(model: str, n: int, steps: int, case: Any, c_ms: float) -> None:
    """The parts of one step of ``model`` on the pile, then its loop and its whole run."""
    from run import pile_2d

    from grainflow.kernels import checks, discrete2d, loop, rates
    from grainflow.simulation import prepare, simulate

    m, state, _ = prepare(pile_2d(n, model))
    u, v = state.u, state.v
    f = np.zeros_like(u)
    un, vn, info = np.empty_like(u), np.empty_like(v), np.zeros(8)
    code, prm, ws = m.loop_family()
    dx = m.grid.dx
    dt = 0.9 * m.stable_step(u, v)
    kinds = np.ascontiguousarray(m.grid.kinds)
    parts: dict[str, float] = {}
    if model == "discrete":
        _, vs, ua, ub, rows, mask, span = ws
        eps = 1e-9 * dx
        parts["step + check, fused (8.1)-(8.2), Section 5"] = best_ms(
            lambda: discrete2d.step_paper_checked(
                u, v, f, kinds, dt, dx, 1.0, 1.0, 1.0, un, vn, vs, rows, mask, span, False,
                case.max_bound, case.tol, 7, info))
        parts["step rate: the two estimates of (8.1)"] = best_ms(
            lambda: rates.estimates_2d(u, v, kinds, dt, dx, 1.0, 1.0, eps, ua, ub, False))
        parts["step rate: the rate from them"] = best_ms(
            lambda: rates.rate_paper_2d(ua, ub, v, kinds, dx, 1.0, rows, False))
    else:
        parts["step (8.1)-(8.2), conservative"] = best_ms(
            lambda: m.step(u, v, f, dt, un, vn))
        parts["check of Section 5"] = best_ms(
            lambda: checks.check_2d_kernel(u, v, un, vn, dx, 1.0, case.max_bound,
                                           case.tol, 7, info, kinds))
    parts["max v (first step of a stretch only)"] = best_ms(
        lambda: discrete2d.field_max(v, np.zeros(u.shape[0])))

    def stretch() -> None:
        ledger = np.array([0.0, np.nan, 0, 0, 0, 0, np.nan, 0])
        ctl = loop.control(1e9, 0.0, 0.9, np.inf, 40, steps, 10.0, 1e-12, 0.0, 7,
                           np.inf, True, False, m.grid.cell_measure, 0.0)
        loop.ADVANCE[code](u.copy(), v.copy(), un, vn, f, ws, prm, ctl, info, ledger,
                           loop.no_program())
    loop_ms = best_ms(stretch, 3) / steps

    def whole() -> None:
        simulate(pile_2d(n, model, max_steps=steps, t_end=1e3))
    run_ms = best_ms(whole, 3) / steps
    print(f"{model}:")
    for name, ms in parts.items():
        print(f"  {name:<52} {ms:8.2f}")
    print(f"  {'compiled loop, per step':<52} {loop_ms:8.2f}   ({c_ms / loop_ms:.2f} of C)")
    print(f"  {'simulate(), per step (setup and frames included)':<52} {run_ms:8.2f}"
          f"   ({c_ms / run_ms:.2f} of C)")


def line_hk(n: int, steps: int) -> int:
    """The parts of one step of 1-D ``hk`` (the pile of ``run.py``'s ``hk`` section, ``f =
    0.5``): each kernel repeated ``steps`` times inside one compiled loop, so that no Python
    call is timed; then the compiled loop, ``simulate()`` and py-pde's step of the same scheme."""
    import pypde_hk
    from numba import njit
    from run import pile_1d

    from grainflow.kernels import checks, continuum1d, loop
    from grainflow.simulation import prepare, simulate

    m, state, _ = prepare(pile_1d(n, "hk", source="0.5"))
    u, v = state.u, np.maximum(state.v, 0.01)
    f = np.full_like(u, 0.5)
    code, prm, ws = m.loop_family()
    dx, scratch = m.grid.dx, np.zeros(n + 2)
    dt = 0.9 * m.stable_step(u, v)
    um, vm, un, vn = (np.empty_like(u) for _ in range(4))
    info = np.zeros(8)
    hk = continuum1d.HK

    @njit
    def stages(count: int, u: Any, v: Any, f: Any, um: Any, vm: Any, un: Any, vn: Any,
               dt: float, dx: float) -> float:  # SSPRK2: Euler, then the convex combination
        out = 0.0
        for _ in range(count):
            out += continuum1d.fused_stage(hk, 0.0, 1.0, dt, u, v, u, v, f, dx, 1.0, 1.0, 1.0,
                                           um, vm)
            out += continuum1d.fused_stage(hk, 0.5, 0.5, dt, u, v, um, vm, f, dx, 1.0, 1.0,
                                           1.0, un, vn)
        return out

    @njit
    def check(count: int, u: Any, v: Any, un: Any, vn: Any, dx: float, info: Any) -> int:
        out = 0
        for _ in range(count):
            out += checks.check_1d(u, v, un, vn, dx, 1.0, 10.0, 1e-12, 7, info)
        return out

    @njit
    def rate(count: int, u: Any, dx: float, scratch: Any) -> float:
        out = 0.0
        for _ in range(count):
            out += continuum1d.drain_rate(hk, u, dx, 1.0, 1.0, 1.0, scratch)
        return out

    @njit
    def bare(count: int, u: Any, v: Any, u_new: Any, v_new: Any, f: Any, ws: Any, prm: Any,
             info: Any) -> float:  # the loop's calls in its order, without its bookkeeping
        dx, alpha, coef, gamma = prm
        t, vmax = 0.0, continuum1d._nonnegative_max(v, ws[2][u.shape[0]:])
        for _ in range(count):
            rate = continuum1d.drain_rate(hk, u, dx, alpha, coef, gamma, ws[2])
            dt = 0.9 * continuum1d.step_bound(rate, vmax, dx, gamma)
            loop._line_step(hk, u, v, f, dt, u_new, v_new, ws, prm)
            if checks.check_1d(u, v, u_new, v_new, dx, alpha, 10.0, 1e-12, 7, info) != 0:
                return -1.0
            t += dt
            u, u_new = u_new, u
            v, v_new = v_new, v
            vmax = info[5]
        return t

    def stretch() -> None:
        ledger = np.array([0.0, np.nan, 0, 0, 0, 0, np.nan, 0])
        ctl = loop.control(1e9, 0.0, 0.9, np.inf, 40, steps, 10.0, 1e-12, 0.0, 7,
                           np.inf, False, False, m.grid.cell_measure, float(f[1:-1].sum()))
        loop.ADVANCE[code](u.copy(), v.copy(), un.copy(), vn.copy(), f, ws, prm, ctl, info,
                           ledger, loop.no_program())

    us = 1e3 / steps  # best_ms of `steps` steps -> microseconds a step
    print(f"one step of 1-D hk, N = {n}, microseconds (best of 5, {steps} steps each)")
    parts: dict[str, Callable[[], Any]] = {
        "the two stages of SSPRK2 (transport, exchange, update)":
            lambda: stages(steps, u, v, f, um, vm, un, vn, dt, dx),
        "the check of Section 5": lambda: check(steps, u, v, un, vn, dx, info),
        "the stable step (drain rate)": lambda: rate(steps, u, dx, scratch)}
    for name, fn in parts.items():
        print(f"  {name:<56} {best_ms(fn) * us:8.2f}")
    print(f"  {'compiled loop, per step':<56} {best_ms(stretch) * us:8.2f}")
    plain = best_ms(lambda: bare(steps, u.copy(), v.copy(), un, vn, f, ws, prm, info)) * us
    print(f"  {'the same calls in a bare loop (no ledger, no landing)':<56} {plain:8.2f}")
    whole = best_ms(lambda: simulate(pile_1d(n, "hk", max_steps=steps, t_end=1e3,
                                             source="0.5")), 3) * us
    print(f"  {'simulate(), per step (setup and frames included)':<56} {whole:8.2f}")
    if pypde_hk.available():
        x = np.linspace(0.0, 1.0, n + 1)
        advance, pstate = pypde_hk.stepper(n, 0.8 * np.minimum(x, 1 - x), v.copy(), dt,
                                           source=0.5)
        py = best_ms(lambda: advance(pstate, 0.0, steps * dt)) * us
        print(f"  {'py-pde custom numba PDE, per step (fixed dt, no checks)':<56} {py:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
