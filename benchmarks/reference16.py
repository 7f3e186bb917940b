"""The yardstick of the 16-direction stencil: a fused C loop of the paper model's step and check.

``c_reference/step2d_16.c`` computes one step of the 2-D ``discrete`` model on the stencil of
16 directions (deposit (8.1), the PAIR splitting coefficients over the eight carriers, upwind
transport (8.2), the outflow) and the stepper's check (Properties 5.1-5.4 with the slope bound
along all 16 directions), with the formulas and order of operations of grainflow's generated
kernels, ``S16.step_paper`` and ``S16.check_stencil`` (:mod:`grainflow.kernels.stencil_codegen`).
:class:`CStep16` builds and loads it; :func:`agree` measures how far it is from grainflow's own
step on random admissible states, on states grainflow reached, and on the pile of ``run.py``.

Run from the repository root::

    python benchmarks/reference16.py             # agreement, then ms per step at n = 1024
    python benchmarks/reference16.py --n 512 --repeats 9
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from breakdown import best_ms  # noqa: E402
from reference2d import ENFORCE_ALL, CStep, admissible_state  # noqa: E402

SOURCE = HERE / "c_reference" / "step2d_16.c"
#: No contraction of ``a*b + c`` into one rounding: the compiled kernels round each operation.
CFLAGS = "-O3 -ffp-contract=off"
#: The info layout of the C loop: node, value, max |du|, max |dv|, max(u+v), max v, outflow.
INFO_SIZE = 7


class CStep16(CStep):
    """The 16-direction C loop loaded with ctypes; ``openmp`` builds with ``-fopenmp``."""

    SOURCE: ClassVar[Path] = SOURCE
    STEM: ClassVar[str] = "step2d_16"
    SYMBOL: ClassVar[str] = "step2d16"
    CFLAGS: ClassVar[str] = CFLAGS


class Grainflow16:
    """grainflow's own 16-direction step and check on the square ``n x n`` table of the pile.

    The table, its open directions and the workspace are those the prepared ``discrete`` model
    hands its compiled loop (``loop_family``); :meth:`__call__` calls the kernels the loop calls
    for that family, ``S16.step_paper`` and then ``S16.check_stencil``.
    """

    def __init__(self, n: int) -> None:
        from run import pile_2d

        from grainflow.kernels import loop
        from grainflow.run.simulation import prepare

        self.scenario = pile_2d(n, "discrete", directions=16)
        self.model, self.state, self.control = prepare(self.scenario)
        code, _prm, ws = self.model.loop_family()
        if code != loop.PAPER_16:
            raise RuntimeError(f"the pile's model is family {code}, not PAPER_16")
        self.kernels = loop.S16
        self.kinds, self.opn = ws[0], ws[1]
        self.vs, self.rows, self.mask, self.share = ws[2], ws[5], ws[6], ws[7]
        self.span = ws[10]
        self.dx = float(self.model.grid.dx)
        self.n = n

    def step(self, u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, alpha: float,
             beta: float, gamma: float, u_new: np.ndarray, v_new: np.ndarray) -> float:
        """``S16.step_paper`` into ``u_new, v_new``; the outflow."""
        return float(self.kernels.step_paper(
            u, v, f, self.kinds, self.opn, dt, self.dx, alpha, beta, gamma, u_new, v_new,
            self.vs, self.rows, self.mask, self.share, self.span, False))

    def check(self, u: np.ndarray, v: np.ndarray, u_new: np.ndarray, v_new: np.ndarray,
              alpha: float, max_bound: float, tol: float, enforce: int, info: np.ndarray) -> int:
        """``S16.check_stencil`` of the step ``(u, v) -> (u_new, v_new)``; its code."""
        return int(self.kernels.check_stencil(u, v, u_new, v_new, self.dx, alpha, max_bound,
                                              tol, enforce, info, self.kinds, self.opn))

    def __call__(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, alpha: float,
        beta: float, gamma: float, max_bound: float, tol: float, enforce: int = ENFORCE_ALL,
    ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """``(code, u_new, v_new, info)`` of one step and its check, ``info`` as the C loop's
        (``info[6]`` the outflow; with a non-finite node only ``info[0:2]`` are the check's)."""
        un, vn = np.empty_like(u), np.empty_like(v)
        info = np.zeros(INFO_SIZE)
        out = self.step(u, v, f, dt, alpha, beta, gamma, un, vn)
        code = self.check(u, v, un, vn, alpha, max_bound, tol, enforce, info)
        info[6] = out
        return code, un, vn, info

    def slopes_ok(self, u: np.ndarray, alpha: float) -> bool:
        """Whether every slope of ``u`` along the open directions is at most ``alpha``."""
        from grainflow.kernels.stencil import stencil

        st = stencil(16)
        for d in range(st.half):
            k, i = np.nonzero(self.opn & np.uint32(1 << d))
            rise = np.abs(u[k, i] - u[k + int(st.dk[d]), i + int(st.di[d])])
            if rise.size and rise.max() > alpha * float(st.h[d]) * self.dx * (1.0 + 1e-12):
                return False
        return True


def rough_state(n: int, rng: np.random.Generator, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """A random state below the critical slope along every direction, with pits and ridges.

    ``u`` is ``0.8*alpha`` times the smallest of the distance to the edge and a few cones
    ``h_j + |x - c_j|`` (a function of Euclidean slope at most 1, so of slope at most
    ``0.8*alpha`` along any segment), plus noise below ``0.04*dx``, rounded to ``0.02*dx`` (exact
    ties) and cut by a plateau; ``v >= 0`` is random with zeros, 0 on the edge.
    """
    dx = 1.0 / n
    x = np.linspace(0.0, 1.0, n + 1)
    yy, xx = np.meshgrid(x, x, indexing="ij")
    base = np.minimum(np.minimum(xx, 1 - xx), np.minimum(yy, 1 - yy))
    for _ in range(4):
        cy, cx, h = rng.random(), rng.random(), 0.2 * rng.random()
        base = np.minimum(base, h + np.hypot(yy - cy, xx - cx))
    u = 0.8 * alpha * base + 0.04 * dx * rng.random((n + 1, n + 1))
    u = np.round(u / (0.02 * dx)) * (0.02 * dx)
    u = np.minimum(u, np.quantile(u, 0.9))  # a plateau
    v = 0.02 * rng.random((n + 1, n + 1)) * (rng.random((n + 1, n + 1)) < 0.6)
    u[0, :] = u[-1, :] = u[:, 0] = u[:, -1] = 0.0
    v[0, :] = v[-1, :] = v[:, 0] = v[:, -1] = 0.0
    return u, v


def _relative(a: np.ndarray | float, b: np.ndarray | float) -> float:
    """Largest ``|a - b| / max(|a|, |b|)`` over the elements (0 where both are 0 or equal)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    scale = np.maximum(np.abs(a), np.abs(b))
    diff = np.where(same, 0.0, np.abs(a - b) / np.where(scale > 0.0, scale, 1.0))
    return float(np.nan_to_num(diff, nan=np.inf).max()) if diff.size else 0.0


def _difference(step: CStep16, threads: int, gf: Grainflow16, u: np.ndarray, v: np.ndarray,
                f: np.ndarray, dt: float, alpha: float, beta: float, gamma: float,
                max_bound: float, tol: float, enforce: int) -> tuple[float, int]:
    """The largest relative difference of one step between the C loop and grainflow (``inf``
    if the codes or the failing nodes differ), and grainflow's code."""
    code, un, vn, info = gf(u, v, f, dt, alpha, beta, gamma, max_bound, tol, enforce)
    un_c, vn_c, info_c = np.empty_like(u), np.empty_like(v), np.zeros(INFO_SIZE)
    code_c = step(u, v, f, dt, gf.dx, alpha, beta, gamma, max_bound, tol, un_c, vn_c, info_c,
                  threads, step.work(gf.n, threads), enforce)
    if code_c != code or info_c[0] != info[0]:
        return float("inf"), code
    parts = [_relative(un_c, un), _relative(vn_c, vn), _relative(info_c[1], info[1]),
             _relative(info_c[6], info[6])]
    if code != 1:  # with a non-finite node, the check leaves the maxima unwritten
        parts.append(_relative(info_c[2:6], info[2:6]))
    return max(parts), code


def _grainflow_states(gf: Grainflow16, rng: np.random.Generator, steps: tuple[int, ...]
                      ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """States grainflow's own steps reach from the pile (with a random source), after each of
    ``steps`` steps of ``0.9`` times the model's stable step, and the source."""
    u, v = gf.state.u.copy(), gf.state.v.copy()
    f = 0.3 * rng.random(u.shape)
    f[0, :] = f[-1, :] = f[:, 0] = f[:, -1] = 0.0
    un, vn, info = np.empty_like(u), np.empty_like(v), np.zeros(INFO_SIZE)
    done = 0
    for target in steps:
        while done < target:
            dt = 0.9 * gf.model.stable_step(u, v)
            gf.step(u, v, f, dt, 1.0, 1.0, 1.0, un, vn)
            if gf.check(u, v, un, vn, 1.0, np.inf, 1e-12, ENFORCE_ALL & ~8, info) != 0:
                raise RuntimeError("grainflow's step from the pile failed its check")
            u, un = un, u
            v, vn = vn, v
            done += 1
        yield u.copy(), v.copy(), f


def ramp_state(n: int, rng: np.random.Generator, alpha: float, d: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """A plane rising along knight's move ``d`` (4-7) at ``1.02*alpha``: steeper than ``alpha``
    along that move only (the axes and diagonals stay below ``0.97*alpha``), edge included, so
    that only the slope check along that direction fails; ``v >= 0`` random."""
    from grainflow.kernels.stencil import stencil

    st = stencil(16)
    a, b = int(st.dk[d]), int(st.di[d])
    k, i = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    u = 1.02 * alpha / n * (a * k + b * i) / float(st.h[d])
    u -= u.min()
    v = 0.01 * rng.random((n + 1, n + 1))
    v[0, :] = v[-1, :] = v[:, 0] = v[:, -1] = 0.0
    return u, v


@dataclass
class Trial:
    """One step to compare: the state, source and parameters, and whether its check must fail."""

    name: str
    u: np.ndarray
    v: np.ndarray
    f: np.ndarray
    dt: float
    alpha: float = 1.0
    beta: float = 1.0
    gamma: float = 1.0
    max_bound: float = np.inf
    tol: float = 1e-12
    enforce: int = ENFORCE_ALL & ~8  # Property 5.1 does not hold with a source
    must_fail: bool = False


def random_trials(gf: Grainflow16, rng: np.random.Generator) -> Iterator[Trial]:
    """(a) Random states: admissible ones (checked below the critical slope along all 16
    directions) with a valid step, with and without a source, with steps a little and far too
    long, with a NaN in the source; with negative ``v`` and the knight's ramps (invalid on
    purpose: the check must fail, at the same node and for the same reason); and states
    grainflow's own steps reach from the pile, with a random source."""
    n = gf.n
    for trial in range(15):
        alpha = 1.0 if trial % 3 == 0 else 0.6 + 0.8 * rng.random()
        beta, gamma = 0.5 + rng.random(), 0.5 + rng.random()
        if trial < 3:
            u, v = admissible_state(n, rng)
            alpha = 1.0
        else:
            u, v = rough_state(n, rng, alpha)
        if not gf.slopes_ok(u, alpha):
            raise RuntimeError(f"trial {trial}: a state above the critical slope")
        prm: dict[str, Any] = {"alpha": alpha, "beta": beta, "gamma": gamma}
        kind = trial % 5
        f = 0.5 * rng.random(u.shape)
        bound = float((u + v).max())
        if kind == 0:  # a valid step with a source everywhere
            yield Trial(f"valid, source {trial}", u, v, f, 0.3 / n, **prm)
        elif kind == 1:  # a valid step, a source on a few nodes: peaks and flats keep v = 0
            f *= rng.random(u.shape) < 0.2
            yield Trial(f"valid, sparse source {trial}", u, v, f, 0.3 / n, **prm)
        elif kind == 2:  # no source, a step a little too long (or not): fails somewhere
            yield Trial(f"long step {trial}", u, v, 0 * f, (0.5 + 1.5 * rng.random()) / n,
                        max_bound=bound, enforce=ENFORCE_ALL, **prm)
        elif kind == 3:  # no source, a step far too long
            yield Trial(f"far too long {trial}", u, v, 0 * f, 200.0 / n, max_bound=bound,
                        enforce=ENFORCE_ALL, must_fail=True, **prm)
        else:  # a NaN in the source
            f[rng.integers(2, n - 1), rng.integers(2, n - 1)] = np.nan
            yield Trial(f"NaN source {trial}", u, v, f, 0.3 / n, must_fail=True, **prm)
    u, v = rough_state(n, rng, 1.0)
    v[rng.random(v.shape) < 0.01] = -1e-3
    yield Trial("negative v", u, v, np.zeros_like(u), 0.3 / n, must_fail=True)
    for d in (4, 5, 6, 7):
        u, v = ramp_state(n, rng, 1.0, d)
        yield Trial(f"knight ramp {d}", u, v, np.zeros_like(u), 0.1 / n, must_fail=True,
                    beta=1.3, gamma=0.7)
    for count, (u, v, f) in zip((3, 10, 30), _grainflow_states(gf, rng, (3, 10, 30)),
                                strict=True):
        yield Trial(f"after {count} steps", u, v, f, 0.9 * gf.model.stable_step(u, v))


def pile_trials(gf: Grainflow16) -> Iterator[Trial]:
    """(b) The pile of ``run.py`` as the stepper takes it (the stable step times ``cfl``, its
    ``max_bound``, ``tol`` and ``enforce``), and with a step 100 times longer."""
    from run import KernelCase

    case = KernelCase(gf.scenario)
    for scale in (1.0, 100.0):
        yield Trial(f"pile, dt x {scale:g}", case.u, case.v, case.f, scale * case.dt,
                    max_bound=case.max_bound, tol=case.tol, enforce=case.enforce)


def compare(step: CStep16, threads: int, gf: Grainflow16, t: Trial) -> tuple[float, int]:
    """The largest relative difference of one step between the C loop and grainflow (``inf``
    if the codes or the failing nodes differ, or a trial that must fail did not), and
    grainflow's code."""
    diff, code = _difference(step, threads, gf, t.u, t.v, t.f, t.dt, t.alpha, t.beta, t.gamma,
                             t.max_bound, t.tol, t.enforce)
    return (float("inf") if t.must_fail and code == 0 else diff), code


def agree(step: CStep16, threads: int, n: int = 48, seed: int = 16,
          report: Callable[[Trial, int, float], None] | None = None) -> float:
    """Largest relative difference between the C loop and grainflow's 16-direction step and
    check over :func:`random_trials` and :func:`pile_trials`: of ``u_new``, ``v_new``, the
    code and ``info`` (failing node and value, max |du|, max |dv|, max(u+v), max v, outflow);
    ``inf`` if a code or a failing node differs, or a trial that must fail did not.
    ``report(trial, code, difference)`` is called after each trial."""
    rng = np.random.default_rng(seed)
    gf = Grainflow16(n)
    worst = 0.0
    for trial in (*random_trials(gf, rng), *pile_trials(gf)):
        diff, code = compare(step, threads, gf, trial)
        if report is not None:
            report(trial, code, diff)
        worst = max(worst, diff)
    return worst


def timings(n: int, repeats: int, serial: CStep16, omp: CStep16 | None
            ) -> list[tuple[str, int, float]]:
    """Milliseconds per step on the pile of ``run.py``, ``n x n`` intervals: the C loop and
    grainflow's kernels (``S16.step_paper`` + ``S16.check_stencil``), on 1 and 2 threads."""
    from run import KernelCase

    from grainflow import threads

    gf = Grainflow16(n)
    case = KernelCase(gf.scenario)
    u, v, f, dt = case.u, case.v, case.f, case.dt
    un, vn = np.empty_like(u), np.empty_like(v)
    info = np.zeros(INFO_SIZE)
    out: list[tuple[str, int, float]] = []

    def grainflow_step() -> None:
        gf.step(u, v, f, dt, 1.0, 1.0, 1.0, un, vn)
        gf.check(u, v, un, vn, 1.0, case.max_bound, case.tol, case.enforce, info)

    for count in (1, 2):
        lib = serial if count == 1 else omp
        if lib is not None:
            work = lib.work(n, count)
            out.append((f"C loop ({lib.flags})", count, best_ms(
                lambda lib=lib, work=work, count=count: lib(
                    u, v, f, dt, gf.dx, 1.0, 1.0, 1.0, case.max_bound, case.tol, un, vn,
                    info, count, work, case.enforce), repeats)))
        with threads.using(count) as used:
            out.append((f"grainflow S16.step_paper + check_stencil ({used} thr)", count,
                        best_ms(grainflow_step, repeats)))
    return out


def pile_agreement(step: CStep16, threads: int, n: int) -> float:
    """The largest relative difference between the C loop and grainflow on the pile of
    ``run.py`` with ``n x n`` intervals only (:func:`pile_trials`)."""
    gf = Grainflow16(n)
    return max(compare(step, threads, gf, trial)[0] for trial in pile_trials(gf))


def main(argv: list[str] | None = None) -> int:
    """Print the agreement of the C loop with grainflow, then the timings."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=1024, help="intervals per side of the timings")
    parser.add_argument("--repeats", type=int, default=5, help="timings: best of this many")
    parser.add_argument("--rounds", type=int, default=1,
                        help="timings: this many rounds, one after the other (noisy machines)")
    parser.add_argument("--agree-n", type=int, default=48, help="intervals of the agreement")
    parser.add_argument("--verbose", action="store_true", help="the agreement of every trial")
    args = parser.parse_args(argv)

    def report(trial: Trial, code: int, diff: float) -> None:
        print(f"    {trial.name:<24} code {code}  difference {diff:.3g}")

    shown = report if args.verbose else None
    serial = CStep16.build(False)
    omp = CStep16.build(True)
    if serial is None:
        print("no C compiler: nothing to compare")
        return 1
    from grainflow import threads

    builds = [("serial build, 1 thread ", serial, 1)]
    if omp is not None:
        builds.append(("OpenMP build, 2 threads", omp, 2))
    print("agreement with grainflow (largest relative difference):")
    for name, lib, count in builds:
        with threads.using(count):
            trials = agree(lib, count, args.agree_n, report=shown)
            pile = pile_agreement(lib, count, args.n)
        print(f"  C loop, {name}: trials at n = {args.agree_n} {trials:.3g}, "
              f"pile at n = {args.n} {pile:.3g}")
    print(f"one step + check of the {args.n}^2 pile, ms (best of {args.repeats}):")
    for _ in range(args.rounds):
        for name, count, ms in timings(args.n, args.repeats, serial, omp):
            print(f"  {count} thread{'s' if count > 1 else ' '}  {name:<52} {ms:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
