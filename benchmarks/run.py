"""grainflow's benchmarks, side by side with the yardsticks, in one run on one machine.

Run from the repository root (py-pde, for the ``hk`` section, comes with
``pip install -e '.[bench]'``; without it that section is skipped)::

    python benchmarks/run.py                       # every section, default sizes
    python benchmarks/run.py --quick               # a smoke run: small sizes, 2 repeats
    python benchmarks/run.py --only 2d --sizes 256,1024,4096 --threads 1,2 --repeats 5
    python benchmarks/run.py --json bench.json     # also keep the rows as JSON
    python benchmarks/run.py --only whole,hk --readme   # the README's table, in Markdown

Sections:

``startup``  ``grainflow --help``; with an empty kernel cache, a first ``grainflow run cone``
             (it compiles the kernels of the 16-direction conservative variant) and
             ``grainflow run pile``; a second ``grainflow run pile`` (it loads them). With
             ``--fresh-install``, in a new virtual environment where this checkout is
             installed as a user installs it (``pip install .``), else in this one.
``1d``       the 1-D discrete kernels with the stepper's check, the NumPy reference of the same
             step, the whole stepper, and the stepper's overhead per step.
``steps``    the adaptive stepper's step count against the largest stable fixed step, under
             the three readings of :data:`READINGS`, on a 1-D and a 2-D pile and on
             ``conveyor`` (a source on an empty table).
``threads``  where a second thread starts to pay on the 2-D kernels (small tables).
``stencils`` both 2-D discrete variants with 4, 8 and 16 directions, and the cost per
             direction against the four-direction kernel.
``2d``       the 2-D discrete kernels with the stepper's check against the fused C loop of
             ``c_reference/step2d.c`` (built here with the system compiler, ``-O3``, and with
             ``-fopenmp`` for more threads) and a plain NumPy version, at each size and thread
             count; memory; time per cell-update across sizes.
``whole``    ``simulate()`` end to end on a 1024^2 pile (one thread and more): both discrete
             variants with 4 and 16 directions, ``hk`` and ``modified``, each with two saved
             frames written to netCDF, interleaved with the fused C loops of the 4- and the
             16-direction step (``c_reference/step2d_16.c``); the 1-D models on N = 1024,
             and ``hk`` with a source that depends on ``t``; the whole-run targets.
``hk``       the 1-D Hadeler-Kuttler model at N = 1024 against the same scheme as a py-pde
             custom numba PDE (``pypde_hk.py``).

Every timing is the best of ``--repeats`` runs, the variants of one comparison interleaved, so
that a load from other processes hits them alike: read the ratios, not the absolute figures.
A *cell-update* is one node advanced by one step (``(n+1)`` or ``(n+1)^2`` nodes per step).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

Row = dict[str, Any]
TARGET_SECONDS = 0.25  # length of one timed repeat


# --- utilities -----------------------------------------------------------------------------


def row(section: str, name: str, grid: str, **kw: Any) -> Row:
    base: Row = {"section": section, "name": name, "grid": grid, "threads": None, "steps": None,
                 "seconds": None, "mcups": None, "vs_c": None, "vs_pypde": None, "mem_mb": None,
                 "note": ""}
    base.update(kw)
    return base


def calibrate(step: Callable[[], Any]) -> int:
    """How many calls of ``step`` fill about :data:`TARGET_SECONDS` (from the best of 3)."""
    step()
    one = math.inf
    for _ in range(3):
        t = time.perf_counter()
        step()
        one = min(one, time.perf_counter() - t)
    return max(1, int(TARGET_SECONDS / max(one, 1e-7)))


#: CPU share of the best repeat of each variant: process CPU time / (wall time * threads).
#: Well below 1 means other processes had the cores during the measurement.
CPU_SHARE: dict[str, float] = {}
#: Cores that everything else took at least during the best repeat of each variant: the
#: machine's busy time (steal time of a virtual machine included) less this process's, less
#: two ticks of the machine's counters (they tick every 10 ms), over the wall time, from
#: ``/proc/stat`` (not measured where it is missing). A variant's own share misses this: a
#: process that takes the second core leaves a one-thread run's share whole.
OTHERS: dict[str, float] = {}
#: Above this many cores taken by everything else, a measurement counts as contended.
OTHERS_LIMIT = 0.15


def machine_busy() -> float | None:
    """CPU seconds the machine has been busy, all cores and steal time, from ``/proc/stat``."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, fields[1:9])
    except (OSError, ValueError):
        return None
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def contention(key: str, threads: int) -> tuple[float, str]:
    """``(share, note)`` of variant ``key`` run on ``threads``: its CPU share, and a note that
    says how it was contended during its best repeat (empty if it was not)."""
    share = CPU_SHARE.get(key, math.nan) / threads
    others = OTHERS.get(key, 0.0)
    parts = []
    if not share > 0.85:
        parts.append(f"{share:.0%} of {threads} core(s)")
    if others > OTHERS_LIMIT:
        parts.append(f"{others:.2f} core(s) taken by other processes")
    return share, ("contended during the best repeat: " + ", ".join(parts)) if parts else ""


def interleaved(variants: dict[str, Callable[[int], Any]], counts: dict[str, int],
                repeats: int) -> dict[str, float]:
    """Best wall time of each variant over ``repeats`` rounds, variants interleaved."""
    best = dict.fromkeys(variants, math.inf)
    for round_ in range(repeats + 1):
        for name, run in variants.items():
            t, c, busy = time.perf_counter(), time.process_time(), machine_busy()
            run(counts[name])
            wall, cpu = time.perf_counter() - t, time.process_time() - c
            after = machine_busy()
            if round_ == 0:  # a warm-up round; it also corrects a calibration spoilt by load
                if wall < TARGET_SECONDS / 3:
                    counts[name] = max(1, int(counts[name] * TARGET_SECONDS / max(wall, 1e-7)))
                continue
            if wall < best[name]:
                best[name] = wall
                CPU_SHARE[name] = cpu / wall
                if busy is not None and after is not None:
                    tick = 1.0 / os.sysconf("SC_CLK_TCK")
                    OTHERS[name] = max(after - busy - cpu - 2 * tick, 0.0) / wall
    return best


def traced_peak_mb(fn: Callable[[], Any]) -> float:
    """Peak of the memory NumPy and Python allocate while ``fn`` runs, in MB."""
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak / 1e6


def rss_mb() -> float:
    """Peak resident memory of this process so far, in MB (Linux reports KB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def cpu_name() -> str:
    """The processor's model name (Linux), else the machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def grainflow_command() -> list[str]:
    exe = Path(sys.executable).parent / "grainflow"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "grainflow.cli"]


def pile_1d(n: int, model: str, max_steps: int | None = None, t_end: float = 4.0,
            source: str = "0") -> Any:
    from grainflow.scenarios import Scenario

    run: dict[str, Any] = {"t_end": t_end, "save_every": t_end}
    if max_steps is not None:
        run["max_steps"] = max_steps
    return Scenario.from_dict({
        "model": {"name": model, "alpha": 1.0, "beta": 1.0, "gamma": 1.0},
        "grid": {"length": 1.0, "n": n},
        "initial": {"u": "0.8*minimum(x, 1 - x)", "v": "0.01*(x > 0.3)*(x < 0.7)"},
        "source": {"f": source},
        "run": run,
    })


def conveyor_1d(n: int, model: str) -> Any:
    """The ``conveyor`` example (a source on an empty table; slopes reach the critical one),
    one frame at the end."""
    from grainflow.examples import example_path
    from grainflow.scenarios import Scenario

    return Scenario.from_toml(example_path("conveyor")).with_overrides(
        {"model.name": model, "grid.n": n, "run.save_every": 3.0})


def pile_2d(n: int, model: str, max_steps: int | None = None, t_end: float = 4.0,
            directions: int | None = None) -> Any:
    from grainflow.scenarios import Scenario

    run: dict[str, Any] = {"t_end": t_end, "save_every": t_end}
    if max_steps is not None:
        run["max_steps"] = max_steps
    stencil = {} if directions is None else {"directions": directions}
    return Scenario.from_dict({
        "model": {"name": model, "alpha": 1.0, "beta": 1.0, "gamma": 1.0, **stencil},
        "grid": {"length": [1.0, 1.0], "n": [n, n]},
        "initial": {"u": "0.8*minimum(minimum(x, 1 - x), minimum(y, 1 - y))",
                    "v": "0.01*((x - 0.5)**2 + (y - 0.5)**2 < 0.1)"},
        "run": run,
    })


def has_2d() -> bool:
    """Whether the 2-D discrete models run (a 2-D scenario builds and a model accepts it)."""
    try:
        from grainflow.kernels import checks, discrete2d  # noqa: F401
        from grainflow.run.simulation import prepare

        prepare(pile_2d(8, "discrete"))
        return hasattr(checks, "check_2d")
    except Exception:  # a missing module or a model that refuses a 2-D grid
        return False


class KernelCase:
    """One model's step plus the stepper's check, repeated from a fixed state."""

    def __init__(self, scenario: Any) -> None:
        from grainflow.run.simulation import prepare
        from grainflow.run.stepping import step_check

        self.model, state, control = prepare(scenario)
        self.grid = scenario.grid
        self.u, self.v = state.u, state.v
        self.f = np.zeros_like(self.u)
        self.un, self.vn = np.empty_like(self.u), np.empty_like(self.v)
        self.info = np.zeros(8)
        self.dt = control.cfl * self.model.stable_step(self.u, self.v)
        self.max_bound = state.max_bound
        self.check, self.enforce, self.tol, _ = step_check(self.model, state, scenario.source(),
                                                           self.grid)
        self.alpha = scenario.params.alpha

    def __call__(self, count: int = 1) -> int:
        code = 0
        for _ in range(count):
            out = self.model.step(self.u, self.v, self.f, self.dt, self.un, self.vn)
            code = self.check(self.u, self.v, self.un, self.vn, self.grid.dx, self.alpha,
                              self.max_bound, self.tol, self.enforce, self.info)
            if out < 0.0:
                code = 99
        return code


# --- section: startup ------------------------------------------------------------------------


def _fresh_install(folder: Path) -> list[str]:
    """``grainflow`` of a new virtual environment in ``folder`` with this checkout installed as
    a user installs it (``pip install .``: no test or benchmark extras, so none of the optional
    libraries that numba and xarray import when they are there, such as scipy and pint)."""
    venv = folder / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    root = Path(__file__).resolve().parent.parent
    subprocess.run([str(venv / "bin" / "pip"), "install", "-q", str(root)], check=True,
                   capture_output=True)
    return [str(venv / "bin" / "grainflow")]


def _extras_here() -> str:
    """The optional libraries in this environment that a run of grainflow imports."""
    import importlib.util

    found = [m for m in ("scipy", "pint") if importlib.util.find_spec(m) is not None]
    return f" ({', '.join(found)} installed here: a plain install lacks them)" if found else ""


def section_startup(args: argparse.Namespace) -> list[Row]:
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="grainflow-bench-") as tmp:
        if args.fresh_install:
            cmd, where = _fresh_install(Path(tmp)), "a fresh install"
        else:
            cmd, where = grainflow_command(), "this environment" + _extras_here()
        best = math.inf
        for _ in range(max(args.repeats, 3)):
            t = time.perf_counter()
            subprocess.run([*cmd, "--help"], capture_output=True, check=True)
            best = min(best, time.perf_counter() - t)
        rows.append(row("startup", "grainflow --help", "-", seconds=best,
                        note=f"{where}; target < 0.3 s: " + ("met" if best < 0.3 else "MISSED")))
        env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
        env.pop("GRAINFLOW_CACHE_DIR", None)
        for name, grid, target in (("cone", "100^2", 20.0), ("pile", "200", None)):
            out = Path(tmp) / f"{name}.nc"
            run = [*cmd, "run", name, "-q", "-o", str(out)]
            t = time.perf_counter()
            subprocess.run(run, capture_output=True, check=True, env=env)
            first = time.perf_counter() - t
            note = "compiles its kernels once per machine"
            if target is not None:
                note += f"; target < {target:g} s: " + ("met" if first < target else "MISSED")
            rows.append(row("startup", f"grainflow run {name}, empty cache", grid, seconds=first,
                            note=note))
        second = math.inf  # run: pile's command, the loop's last
        for _ in range(max(args.repeats, 3)):
            t = time.perf_counter()
            subprocess.run([*run, "--overwrite"], capture_output=True, check=True, env=env)
            second = min(second, time.perf_counter() - t)
        rows.append(row("startup", "grainflow run pile, second run", "200", seconds=second,
                        note="target < 2 s: " + ("met" if second < 2.0 else "MISSED")))
    return rows


# --- section: 1d -----------------------------------------------------------------------------


def section_1d(args: argparse.Namespace) -> list[Row]:
    from grainflow.reference import discrete, discrete_conservative
    from grainflow.run.simulation import simulate

    rows: list[Row] = []
    n = 1024
    refs = {"discrete": discrete.reference_step, "discrete-conservative":
            discrete_conservative.reference_step}
    for model in ("discrete", "discrete-conservative"):
        case = KernelCase(pile_1d(n, model))
        ref = refs[model]

        def numpy_run(count: int, case: KernelCase = case, ref: Any = ref) -> None:
            for _ in range(count):
                ref(case.u, case.v, case.f, case.dt, case.grid.dx, case.model.params)

        def stepper_run(count: int, model: str = model) -> None:
            stepper_run.ds = simulate(pile_1d(n, model, max_steps=count, t_end=1e3))  # type: ignore[attr-defined]

        variants: dict[str, Callable[[int], Any]] = {
            "kernel": case, "numpy": numpy_run, "stepper": stepper_run}
        counts = {k: calibrate(partial(v, 1)) for k, v in variants.items()}
        counts["stepper"] = max(counts["kernel"] // 4, 50)
        best = interleaved(variants, counts, args.repeats)
        nodes = n + 1
        k_rate = counts["kernel"] * nodes / best["kernel"] / 1e6
        rows.append(row("1d", f"{model} kernel + check", str(n), threads=1,
                        steps=counts["kernel"], seconds=best["kernel"], mcups=k_rate))
        np_rate = counts["numpy"] * nodes / best["numpy"] / 1e6
        rows.append(row("1d", f"{model} NumPy reference", str(n), threads=1,
                        steps=counts["numpy"], seconds=best["numpy"], mcups=np_rate,
                        note=f"the kernel is {k_rate / np_rate:.0f}x faster"))
        steps = int(stepper_run.ds.attrs["steps"])  # type: ignore[attr-defined]
        wall = float(stepper_run.ds.attrs["wall_seconds"])  # type: ignore[attr-defined]
        rows.append(row("1d", f"{model} whole stepper (simulate)", str(n), threads=1, steps=steps,
                        seconds=wall, mcups=steps * nodes / wall / 1e6,
                        note=f"{wall / steps * 1e6:.1f} us/step vs kernel+check "
                             f"{best['kernel'] / counts['kernel'] * 1e6:.1f} us/step"))
    # the stepper's own cost per step: a tiny mesh, where the kernels cost almost nothing (a
    # source keeps the run from reaching its static state)
    tiny = 16
    case = KernelCase(pile_1d(tiny, "discrete-conservative"))
    k_count = calibrate(partial(case, 1))

    def tiny_stepper(count: int) -> None:
        tiny_stepper.ds = simulate(  # type: ignore[attr-defined]
            pile_1d(tiny, "discrete-conservative", max_steps=count, t_end=1e6, source="0.1"))

    counts = {"kernel": k_count, "stepper": 2000}
    best = interleaved({"kernel": case, "stepper": tiny_stepper}, counts, args.repeats)
    k_count = counts["kernel"]  # the warm-up round may have lengthened it
    ds = tiny_stepper.ds  # type: ignore[attr-defined]
    per_step = float(ds.attrs["wall_seconds"]) / int(ds.attrs["steps"])
    overhead = per_step - best["kernel"] / k_count
    rows.append(row("1d", "stepper overhead per step", str(tiny), threads=1,
                    steps=int(ds.attrs["steps"]), seconds=float(ds.attrs["wall_seconds"]),
                    note=f"{overhead * 1e6:.1f} us/step on top of kernel+check "
                         f"({best['kernel'] / k_count * 1e6:.1f} us)"))
    return rows


# --- section: steps (adaptive vs largest stable fixed step) ---------------------------------


#: The readings of "the largest stable fixed step" (see docs/performance.md):
#: ``checks``  every step's result passes the checks of Section 5;
#: ``strong``  and the step keeps the scheme's strong stability: each forward Euler part of an
#:             SSP stage is within the model's ``stable_step`` at the state that part starts
#:             from (continuum models); the step is within the exact transport rate of the
#:             current state, ``discrete_bounds.paper_transport_rate``, without the cap at one
#:             critical neighbour that ``stable_step`` adds (discrete models): each update a
#:             convex combination;
#: ``bound``   and the step is within the model's own ``stable_step`` (``cfl = 1``).
READINGS = ("checks", "strong", "bound")


class ModelStep:
    """One step of a model from its own methods: its step, or the stages of its SSP scheme
    (the step the compiled loop makes, bit for bit: ``tests/test_registry.py``)."""

    def __init__(self, model: Any, shape: tuple[int, ...]) -> None:
        from grainflow.models.continuum import SCHEMES

        self.model = model
        self.discrete = model.kind == "discrete"
        self.stages = SCHEMES[getattr(model, "scheme", "euler")]
        self.bound = math.inf
        self.du, self.dv = np.zeros(shape), np.zeros(shape)

    def __call__(self, u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float,
                 u_new: np.ndarray, v_new: np.ndarray) -> float:
        from grainflow.kernels.stages import ssp_stage

        if self.discrete:
            return float(self.model.step(u, v, f, dt, u_new, v_new, self.bound))
        out, cu, cv = 0.0, u, v
        for a, b in self.stages:
            rate = self.model.tendency(cu, cv, f, self.du, self.dv)
            ssp_stage(a, b, dt, u.reshape(-1), v.reshape(-1), cu.reshape(-1), cv.reshape(-1),
                      self.du.reshape(-1), self.dv.reshape(-1), u_new.reshape(-1),
                      v_new.reshape(-1))
            out, cu, cv = b * (out + dt * rate), u_new, v_new
        return out


class FixedRun:
    """Fixed steps of one scenario, made as the stepper makes them (:class:`ModelStep`)."""

    def __init__(self, scenario: Any) -> None:
        from grainflow.run import stepping
        from grainflow.run.simulation import prepare

        self.model, state, _ = prepare(scenario)
        self.scenario, self.grid = scenario, scenario.grid
        self.u0, self.v0, self.max_bound = state.u, state.v, state.max_bound
        source = scenario.source()
        self.f = source.at(0.0)
        self.advance = ModelStep(self.model, state.u.shape)
        if source.is_zero:  # the level of Property 5.1, passed when nothing pours
            self.advance.bound = state.max_bound
        self.check, self.enforce, self.tol, _ = stepping.step_check(self.model, state, source,
                                                                    self.grid)

    def strongly_stable(self, u: np.ndarray, v: np.ndarray, dt: float) -> bool:
        """Whether a step of ``dt`` from ``(u, v)`` keeps the scheme's strong stability."""
        from grainflow.kernels.stages import ssp_stage
        from grainflow.models.discrete_bounds import paper_transport_rate

        model, adv = self.model, self.advance
        if adv.discrete:  # v* >= 0, (4.4), and the transport a convex combination
            p, dx, vmax = model.params, self.grid.dx, float(v.max())
            if dt > 1.0 / (p.gamma * p.alpha) or (vmax > 0.0 and dt > dx / (p.gamma * vmax)):
                return False
            if model.conservative:  # total outflow <= v*: the shares sum to 1, drops <= alpha*dx
                return p.beta <= 0.0 or dt <= dx / (p.beta * p.alpha)
            rate = paper_transport_rate(model, u, v, dt)
            return rate <= 0.0 or dt <= dx * dx / (p.beta * rate)
        su, sv = np.empty_like(u), np.empty_like(v)
        cu, cv = u, v
        for a, b in adv.stages:  # the stages of the scheme, each forward Euler part checked
            if dt > model.stable_step(cu, cv):  # monotone at the state it starts from
                return False
            model.tendency(cu, cv, self.f, adv.du, adv.dv)
            ssp_stage(a, b, dt, u.reshape(-1), v.reshape(-1), cu.reshape(-1), cv.reshape(-1),
                      adv.du.reshape(-1), adv.dv.reshape(-1), su.reshape(-1), sv.reshape(-1))
            cu, cv = su, sv
        return True

    def ok(self, dt: float, t_final: float, reading: str = "checks") -> bool:
        """Whether fixed steps of ``dt`` reach ``t_final``, each step valid by ``reading``."""
        u, v = self.u0.copy(), self.v0.copy()
        un, vn = np.empty_like(u), np.empty_like(v)
        info = np.zeros(8)
        with np.errstate(all="ignore"):
            for _ in range(math.ceil(t_final / dt - 1e-9)):
                if reading == "bound" and dt > self.model.stable_step(u, v):
                    return False
                if reading == "strong" and not self.strongly_stable(u, v, dt):
                    return False
                if self.advance(u, v, self.f, dt, un, vn) < 0.0:
                    return False
                if self.check(u, v, un, vn, self.grid.dx, self.scenario.params.alpha,
                              self.max_bound, self.tol, self.enforce, info):
                    return False
                u, un = un, u
                v, vn = vn, v
        return True

    def growth(self, dt: float, t_final: float, eps: float = 1e-10) -> float:
        """Largest ``|delta|/eps`` over the run of fixed steps, ``delta`` the difference that a
        seeded perturbation of size ``eps`` of the rolling layer (where it is positive) makes:
        about 1 or less where the step is linearly stable, growing where it is not; NaN when
        nothing rolls at the start."""
        if not (self.v0 > 0).any():
            return math.nan  # nothing rolls at the start: nothing to perturb
        rng = np.random.default_rng(20261213)
        a = [self.u0.copy(), self.v0.copy()]
        b = [self.u0.copy(), self.v0 + eps * rng.random(self.v0.shape) * (self.v0 > 0)]
        un, vn = np.empty_like(self.u0), np.empty_like(self.v0)
        worst = 0.0
        with np.errstate(all="ignore"):
            for _ in range(math.ceil(t_final / dt - 1e-9)):
                for s in (a, b):
                    self.advance(s[0], s[1], self.f, dt, un, vn)
                    s[0], un = un, s[0]
                    s[1], vn = vn, s[1]
                diff = max(float(np.abs(a[0] - b[0]).max()), float(np.abs(a[1] - b[1]).max()))
                if not math.isfinite(diff):
                    return math.inf
                worst = max(worst, diff / eps)
        return worst


def largest_fixed_step(run: FixedRun, t_final: float, steps: int, reading: str,
                       rounds: int) -> float:
    """The largest fixed step for which :meth:`FixedRun.ok` holds, by bisection."""
    lo = t_final / steps / 4
    while not run.ok(lo, t_final, reading):
        lo /= 2
    hi = lo * 2
    while run.ok(hi, t_final, reading):
        lo, hi = hi, hi * 2
    for _ in range(rounds):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if run.ok(mid, t_final, reading) else (lo, mid)
    return lo


def section_steps(args: argparse.Namespace) -> list[Row]:
    from grainflow.run.simulation import simulate

    rows: list[Row] = []
    cases: list[tuple[str, str, Callable[[int, str], Any], int]] = [
        ("1-D pile", "200", pile_1d, 200), ("1-D conveyor", "200", conveyor_1d, 200)]
    if has_2d():
        size = 32 if args.quick else 64
        cases.append(("2-D pile", f"{size}^2", pile_2d, size))
    for label, grid, build, size in cases:
        for model in ("discrete", "discrete-conservative", "hk", "modified"):
            if model in ("hk", "modified") and label.startswith("2-D") and args.quick:
                continue
            sc = build(size, model)
            ds = simulate(sc)
            steps, rejected = int(ds.attrs["steps"]), int(ds.attrs["rejected_steps"])
            t_final = float(ds.attrs["static_time"]) if ds.attrs["static"] else float(
                ds["time"][-1])
            run = FixedRun(sc)
            parts = []
            for reading in READINGS:
                lo = largest_fixed_step(run, t_final, steps, reading, 10 if args.quick else 16)
                fixed = math.ceil(t_final / lo - 1e-9)
                ratio = (steps + rejected) / fixed
                verdict = "met" if ratio <= 1.25 else "MISSED"
                grow = run.growth(lo, t_final)
                growth = "n/a" if math.isnan(grow) else f"{grow:.3g}"
                parts.append(f"{reading}: step {lo:.4g}, {fixed} steps, ratio {ratio:.2f} "
                             f"({verdict}), perturbation growth {growth}")
            rows.append(row("steps", f"{label}, {model}: adaptive vs fixed", grid,
                            steps=steps + rejected,
                            note=f"{steps} accepted + {rejected} rejected to t={t_final:.4g}; "
                                 "largest fixed step valid by " + "; ".join(parts)
                                 + " (target <= 1.25)"))
    return rows


# --- section: 2d (one worker process per size) ----------------------------------------------


def c_loops(case: KernelCase, threads: list[int], cflags: str,
            variants: dict[str, Callable[[int], Any]], meta: dict[str, dict[str, Any]],
            sixteen: bool = False) -> None:
    """The fused C loop of ``c_reference/step2d.c`` on ``case``'s state, as variants
    ``C@t`` (built here, checked against NumPy before it is timed); with ``sixteen``, that of
    the 16-direction stencil, ``c_reference/step2d_16.c``, as ``C16@t`` (checked against
    grainflow's own 16-direction step: it must agree to the last bit)."""
    import reference2d as ref
    import reference16 as ref16

    u, v, f = case.u, case.v, case.f
    n = u.shape[0] - 1
    un, vn, info = np.empty_like(u), np.empty_like(v), np.zeros(7)
    args_c = (f, case.dt, case.grid.dx, 1.0, 1.0, 1.0, case.max_bound, case.tol)
    build: Any = ref.CStep.build
    if sixteen:  # each operation rounded as the compiled kernels round it
        build, cflags = ref16.CStep16.build, f"{cflags} -ffp-contract=off"
    build_dir = Path(tempfile.mkdtemp(prefix="grainflow-bench-"))
    try:
        serial = build(False, cflags, build_dir)
        omp = build(True, cflags, build_dir) if max(threads) > 1 else None
    finally:  # the loaded libraries stay mapped; their files are not needed any more
        shutil.rmtree(build_dir, ignore_errors=True)
    c_mem = (5 * u.size * 8) / 1e6
    key = "C16" if sixteen else "C"
    for step, thread_counts in ((serial, [1]), (omp, [t for t in threads if t > 1])):
        if step is None:
            continue
        for t in thread_counts:
            work = step.work(n, t)
            err = ref16.agree(step, t) if sixteen else ref.agree(step, t)
            if not (err == 0.0 if sixteen else err < 1e-12):
                raise SystemExit(f"the {key} loop disagrees by {err}: not timing it")

            def run_c(count: int, step: Any = step, t: int = t, work: np.ndarray = work) -> None:
                for _ in range(count):
                    step(u, v, *args_c, un, vn, info, t, work)
            variants[f"{key}@{t}"] = run_c
            what = "C loop of the 16-direction stencil" if sixteen else "C loop"
            meta[f"{key}@{t}"] = {"name": f"{what} {step.flags}", "threads": t,
                                  "mem_mb": c_mem + work.nbytes / 1e6}


def worker_2d(n: int, threads: list[int], repeats: int, numpy_max: int, cflags: str) -> list[Row]:
    import reference2d as ref

    from grainflow import threads as gthreads

    rows: list[Row] = []
    grid = f"{n}^2"
    nodes = (n + 1) ** 2
    variants: dict[str, Callable[[int], Any]] = {}
    meta: dict[str, dict[str, Any]] = {}

    for model in ("discrete", "discrete-conservative"):
        KernelCase(pile_2d(8, model))(1)  # load the compiled kernels before tracing memory
        mem = traced_peak_mb(partial(lambda m: KernelCase(pile_2d(n, m))(1), model))
        case = KernelCase(pile_2d(n, model))
        for t in threads:
            def run(count: int, case: KernelCase = case, t: int = t) -> None:
                with gthreads.using(t):
                    case(count)
            variants[f"{model}@{t}"] = run
            meta[f"{model}@{t}"] = {"name": f"grainflow {model} + check", "threads": t,
                                    "mem_mb": mem, "ref": f"C@{t}"}
    case = KernelCase(pile_2d(n, "discrete"))
    u, v, f = case.u, case.v, case.f
    args_c = (f, case.dt, case.grid.dx, 1.0, 1.0, 1.0, case.max_bound, case.tol)
    c_loops(case, threads, cflags, variants, meta)
    if n <= numpy_max:
        def run_np(count: int) -> None:
            for _ in range(count):
                ref.numpy_step(u, v, *args_c)
        variants["numpy"] = run_np
        meta["numpy"] = {"name": "NumPy, vectorised", "threads": 1,
                         "mem_mb": traced_peak_mb(lambda: run_np(1)), "ref": "C@1"}
    counts = {k: calibrate(partial(r, 1)) for k, r in variants.items()}
    # the whole stepper (step proposal, checks, static test; saved frames not recorded), timed
    # by its own clock, interleaved with the rest
    from grainflow.run.simulation import prepare
    from grainflow.run.stepping import evolve

    t_max = max(threads)
    runs: dict[str, Any] = {}
    for model in ("discrete", "discrete-conservative"):
        def whole(count: int, model: str = model) -> None:
            sc = pile_2d(n, model, max_steps=count, t_end=1e3)
            instance, state, control = prepare(sc)
            source = sc.source()
            with gthreads.using(t_max):
                t = time.perf_counter()
                out = evolve(instance, state, source, sc.grid, control, lambda s: None)
                w = time.perf_counter() - t
            if w < runs.get(model, (math.inf,))[0]:
                t_run = out.static_time if out.static_time is not None else state.t
                runs[model] = (w, state.steps, state.rejected, t_run)
        variants[f"whole {model}"] = whole
        counts[f"whole {model}"] = max(10, counts[f"{model}@{t_max}"])
    best = interleaved(variants, counts, repeats)
    rates = {k: counts[k] * nodes / best[k] / 1e6 for k in variants if k in meta}
    for key, m in meta.items():
        c_key = m.get("ref")
        share, note = contention(key, m["threads"])
        rows.append(row("2d", m["name"], grid, threads=m["threads"], steps=counts[key],
                        seconds=best[key], mcups=rates[key], mem_mb=m["mem_mb"],
                        vs_c=rates[key] / rates[c_key] if c_key in rates else None,
                        cpu_share=share, contended=bool(note), note=note))
    for model, (w, s, rejected, t_run) in runs.items():
        rate = s * nodes / w / 1e6
        c_key = f"C@{t_max}"
        rows.append(row("2d", f"grainflow {model}, whole stepper", grid, threads=t_max,
                        steps=s, seconds=w, mcups=rate,
                        vs_c=rate / rates[c_key] if c_key in rates else None,
                        note=f"{rejected} rejected; mean step {t_run / s:.3g} "
                             f"({t_run / s / (1.0 / n):.3g} dx)"))
    rows.append(row("2d", "worker process peak RSS", grid, mem_mb=rss_mb()))
    return rows


def worker_memory(n: int, model: str) -> list[Row]:
    """A real ``simulate`` of a few steps with two saved frames: the process's peak memory."""
    import grainflow.io  # noqa: F401  (import everything a run imports before the baseline)
    from grainflow.run.simulation import simulate

    base = rss_mb()
    sc = pile_2d(n, model, max_steps=3, t_end=1e3)
    ds = simulate(sc)
    frames = sum(ds[name].nbytes for name in ("u", "v")) / 1e6
    peak = rss_mb()
    held = peak - base - frames
    return [row("memory", f"grainflow {model}, simulate()", f"{n}^2",
                steps=int(ds.attrs["steps"]), mem_mb=peak,
                note=f"{held:.0f} MB above the imports, besides {frames:.0f} MB of "
                     f"{ds.sizes['time']} saved frames (target < 1500 MB: "
                     f"{'met' if held < 1500 else 'MISSED'})")]


def run_worker(argv: list[str]) -> list[Row]:
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), *argv],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        msg = (out.stderr.strip().splitlines() or ["failed"])[-1]
        return [row("2d", "worker failed", argv[3], note=msg)]
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def section_2d(args: argparse.Namespace) -> list[Row]:
    if not has_2d():
        return [row("2d", "skipped", "-", note="the 2-D discrete models do not run yet")]
    from reference2d import compiler

    if compiler() is None:
        note = "no C compiler: the C columns are skipped"
    else:
        note = ""
    rows: list[Row] = []
    for n in args.sizes:
        rows += run_worker(["--worker", "2d", "--n", str(n), "--threads",
                            ",".join(map(str, args.threads)), "--repeats", str(args.repeats),
                            f"--cflags={args.cflags}"])
    if not args.quick:
        big = max(args.sizes)
        for model in ("discrete", "discrete-conservative"):
            rows += run_worker(["--worker", "memory", "--n", str(big), "--model", model])
    if note:
        rows.append(row("2d", "note", "-", note=note))
    return rows


# --- section: whole (``simulate()`` end to end against the fused C loop) ------------------

#: The runs of the ``whole`` section: ``(model, directions)``.
WHOLE_RUNS: tuple[tuple[str, int | None], ...] = (
    ("discrete", None), ("discrete-conservative", None), ("discrete", 16),
    ("discrete-conservative", 16), ("hk", None), ("modified", None))


#: The 1-D runs of the ``whole`` section: ``(model, source)``; a source that depends on ``t``
#: runs in the compiled loop too.
#: A source everywhere keeps the rolling layer alive, so every step does the same work.
WHOLE_RUNS_1D: tuple[tuple[str, str], ...] = (
    ("discrete", "0.5"), ("discrete-conservative", "0.5"), ("hk", "0.5"), ("modified", "0.5"),
    ("hk", "0.5*(1 + sin(t))"), ("discrete-conservative", "0.5*(1 + sin(t))"))


def worker_whole(n: int, threads: list[int], repeats: int, cflags: str) -> list[Row]:
    """``simulate()`` of the 2-D pile, end to end (the scenario's layers, the loop, two saved
    frames, the netCDF file), interleaved with the fused C loops of the 4- and 16-direction
    steps."""
    from grainflow import threads as gthreads
    from grainflow.simulation import simulate

    nodes = (n + 1) ** 2
    steps = int(min(3000, max(20, 300 * (1024 / n) ** 2)))
    variants: dict[str, Callable[[int], Any]] = {}
    meta: dict[str, dict[str, Any]] = {}
    c_loops(KernelCase(pile_2d(n, "discrete")), threads, cflags, variants, meta)
    c_loops(KernelCase(pile_2d(n, "discrete", directions=16)), threads, cflags, variants, meta,
            sixteen=True)
    plain_loops(n, threads, variants, meta)
    out_dir = Path(tempfile.mkdtemp(prefix="grainflow-bench-"))
    taken: dict[str, int] = {}
    try:
        for model, directions in WHOLE_RUNS:
            simulate(pile_2d(8, model, max_steps=3, directions=directions))  # compile or load
            label = model + ("" if directions is None else f", {directions} directions")
            for t in threads:
                def run(count: int, model: str = model, d: int | None = directions,
                        t: int = t, key: str = f"{label}@{t}") -> None:
                    sc = pile_2d(n, model, max_steps=count, t_end=1e3, directions=d)
                    with gthreads.using(t):
                        ds = simulate(sc, out=out_dir / "run.nc", overwrite=True)
                    taken[key] = int(ds.attrs["steps"])
                variants[f"{label}@{t}"] = run
                ref = (f"plain {model}@{t}" if f"plain {model}@{t}" in variants
                       else f"C16@{t}" if directions == 16 else f"C@{t}")
                meta[f"{label}@{t}"] = {"name": f"grainflow run {label}", "threads": t,
                                        "ref": ref, "model": model, "directions": directions}
        counts = dict.fromkeys(variants, steps)
        for model, source in WHOLE_RUNS_1D:  # 1-D, one thread: 1025 nodes
            sc8 = pile_1d(8, model, max_steps=3, source=source)
            simulate(sc8)
            label = f"{model}, 1-D, f = {source}"

            def run1(count: int, model: str = model, source: str = source,
                     key: str = f"{label}@1") -> None:
                sc = pile_1d(1024, model, max_steps=count, t_end=1e3, source=source)
                with gthreads.using(1):
                    ds = simulate(sc, out=out_dir / "run.nc", overwrite=True)
                taken[key] = int(ds.attrs["steps"])
            variants[f"{label}@1"] = run1
            meta[f"{label}@1"] = {"name": f"grainflow run {label}", "threads": 1,
                                  "model": model, "grid": "1024"}
            counts[f"{label}@1"] = 20_000
        best = interleaved(variants, counts, repeats)
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    size = {k: 1025 if meta.get(k, {}).get("grid") else nodes for k in variants}
    rates = {k: taken.get(k, counts[k]) * size[k] / best[k] / 1e6 for k in variants}
    rows: list[Row] = []
    for key, m in meta.items():
        c_key = m.get("ref")
        share, note = contention(key, m["threads"])
        # a ratio is undecided when either of its two measurements was contended
        contended = bool(note) or bool(c_key in meta
                                       and contention(c_key, meta[c_key]["threads"])[1])
        one_d = bool(m.get("grid"))
        if one_d:
            c_key = None
        elif m.get("directions") == 16:
            note = "; ".join(x for x in ("against the C loop of the 16-direction stencil "
                                         "(the paper form)", note) if x)
        rows.append(row("whole", m["name"], m.get("grid", f"{n}^2"), threads=m["threads"],
                        steps=taken.get(key, counts[key]), seconds=best[key], mcups=rates[key],
                        vs_c=rates[key] / rates[c_key] if c_key in rates else None,
                        cpu_share=share, contended=contended, note=note,
                        ref=meta[c_key]["name"] if c_key in meta else None))
    return rows


def plain_loops(n: int, threads: list[int], variants: dict[str, Callable[[int], Any]],
                meta: dict[str, dict[str, Any]]) -> None:
    """The 2-D ``hk`` and ``modified`` schemes as plain numba loops (``plain2d.py``) on the
    pile, as variants ``plain MODEL@t``: the yardsticks of the whole runs of those models,
    checked against the models' own kernels before they are timed."""
    import plain2d

    from grainflow import threads as gthreads
    from grainflow.run.simulation import prepare

    for model in ("hk", "modified"):
        err = plain2d.agree(pile_2d(32, model))
        if err != 0.0:
            raise SystemExit(f"the plain {model} loop disagrees with grainflow by {err}")
        m, state, _ = prepare(pile_2d(n, model))
        loop = plain2d.PlainLoop(m, state.u, state.v, 0.5 * m.stable_step(state.u, state.v))
        loop(1)  # compile
        for t in threads:
            def run(count: int, loop: Any = loop, t: int = t) -> None:
                with gthreads.using(t):
                    loop(count)
            variants[f"plain {model}@{t}"] = run
            meta[f"plain {model}@{t}"] = {
                "name": f"plain numba loop of the {model} scheme (fixed dt, no checks)",
                "threads": t}


def section_whole(args: argparse.Namespace) -> list[Row]:
    # 1024 intervals: at 1023 (rows of 1024 nodes) the C loop loses half its speed to cache
    # aliasing between neighbouring rows, and the ratios would flatter grainflow
    n = min(args.sizes) if args.quick else (args.whole_n or 1024)
    return run_worker(["--worker", "whole", "--n", str(n), "--threads",
                       ",".join(map(str, args.threads)), "--repeats", str(args.repeats),
                       f"--cflags={args.cflags}"])


# --- section: stencils (the cost of 8 and 16 directions) ------------------------------------


def section_stencils(args: argparse.Namespace) -> list[Row]:
    """Step + check of both discrete variants with 4, 8 and 16 directions on one thread, and
    the cost per direction against the four-direction kernel of the same variant."""
    from grainflow import threads as gthreads

    rows: list[Row] = []
    n = min(args.sizes) if args.quick else 512
    for model in ("discrete", "discrete-conservative"):
        cases = {d: KernelCase(pile_2d(n, model, directions=d)) for d in (4, 8, 16)}
        variants: dict[str, Callable[[int], Any]] = {}
        for d, case in cases.items():
            def run(count: int, case: KernelCase = case) -> None:
                with gthreads.using(1):
                    case(count)
            variants[str(d)] = run
        counts = {k: calibrate(partial(r, 1)) for k, r in variants.items()}
        best = interleaved(variants, counts, args.repeats)
        per = {d: best[str(d)] / counts[str(d)] / d for d in cases}
        nodes = (n + 1) ** 2
        for d in cases:
            rows.append(row("stencils", f"{model} + check, {d} directions", f"{n}^2", threads=1,
                            seconds=best[str(d)] / counts[str(d)],
                            mcups=counts[str(d)] * nodes / best[str(d)] / 1e6,
                            note=f"{per[d] / per[4]:.2f}x the 4-direction cost per direction"
                                 + ("" if d == 4 else " (target <= 1.5)")))
    return rows


# --- section: threads (where a second thread starts to pay) --------------------------------


def section_threads(args: argparse.Namespace) -> list[Row]:
    from grainflow import threads as gthreads

    if not has_2d():
        return [row("threads", "skipped", "-", note="the 2-D discrete models do not run yet")]
    rows: list[Row] = []
    top = max(args.threads)
    if top < 2:
        return rows
    for n in (32, 64, 128, 181, 256):
        case = KernelCase(pile_2d(n, "discrete"))
        variants: dict[str, Callable[[int], Any]] = {}
        for t in (1, top):
            def run(count: int, t: int = t, case: KernelCase = case) -> None:
                with gthreads.using(t):
                    case(count)
            variants[str(t)] = run
        counts = {k: calibrate(partial(r, 1)) for k, r in variants.items()}
        best = interleaved(variants, counts, args.repeats)
        speedup = (counts[str(top)] / best[str(top)]) / (counts["1"] / best["1"])
        nodes = (n + 1) ** 2
        notes = {t: contention(str(t), t)[1] for t in (1, top)}
        busy = "".join(f"; {t} thread(s): {x}" for t, x in notes.items() if x)
        rows.append(row("threads", f"discrete + check, {top} threads over 1", f"{n}^2",
                        threads=top, mcups=counts[str(top)] * nodes / best[str(top)] / 1e6,
                        note=f"{speedup:.2f}x at {nodes} nodes ({nodes // top} per thread; "
                             f"the automatic choice takes {gthreads.choose(nodes)} here){busy}"))
    return rows


def python_loop_run(scenario: Any) -> tuple[int, float]:
    """``(steps, seconds)`` of a run that hands every step back to Python (``burst=1``): what
    stretches of steps in the compiled loop save.
    """
    import dataclasses

    from grainflow.run import stepping
    from grainflow.run.simulation import prepare

    model, state, control = prepare(scenario)
    control = dataclasses.replace(control, burst=1)
    start = time.perf_counter()
    stepping.evolve(model, state, scenario.source(), scenario.grid, control, lambda s: None)
    return state.steps, time.perf_counter() - start


# --- section: hk -----------------------------------------------------------------------------


def section_hk(args: argparse.Namespace) -> list[Row]:
    import pypde_hk

    from grainflow.models import MODELS
    from grainflow.run.simulation import simulate

    if "hk" not in MODELS:
        return [row("hk", "skipped", "-", note="MODELS['hk'] is not registered")]
    if not pypde_hk.available():
        return [row("hk", "skipped", "-",
                    note="py-pde is not installed (pip install -e '.[bench]')")]
    n = 1024
    nodes = n + 1
    src = 0.5  # a source keeps the rolling layer alive: every step does the same work
    probe = simulate(pile_1d(n, "hk", max_steps=200, t_end=1e3, source=str(src)))
    dt = float(probe["time"][-1]) / int(probe.attrs["steps"])  # grainflow's mean step
    steps = 4000 if args.quick else 20000

    def gf(count: int) -> None:
        gf.ds = simulate(  # type: ignore[attr-defined]
            pile_1d(n, "hk", max_steps=count, t_end=1e3, source=str(src)))

    x = np.linspace(0.0, 1.0, nodes)
    u0 = 0.8 * np.minimum(x, 1 - x)
    v0 = 0.01 * ((x > 0.3) & (x < 0.7))
    advance, state = pypde_hk.stepper(n, u0, v0, dt, source=src)

    def pp(count: int) -> None:
        state.data[0] = u0
        state.data[1] = v0
        advance(state, 0.0, count * dt)

    # the same scheme? 100 SSPRK2 steps of grainflow's tendency against py-pde's
    from grainflow.models.base import Params

    model = MODELS["hk"](Params(), pile_1d(n, "hk").grid)
    u, v, f = u0.copy(), v0.copy(), np.full(nodes, src)
    f[0] = f[-1] = 0.0
    du, dv = np.zeros(nodes), np.zeros(nodes)
    for _ in range(100):
        model.tendency(u, v, f, du, dv)
        u1, v1 = u + dt * du, v + dt * dv
        model.tendency(u1, v1, f, du, dv)
        u, v = 0.5 * (u + u1 + dt * du), 0.5 * (v + v1 + dt * dv)
    pp(100)
    diff = max(float(np.abs(state.data[0] - u).max()), float(np.abs(state.data[1] - v).max()))
    timed = f"{src} + 0*t"  # the same source, as one that depends on t: a compiled program

    def gf_timed(count: int) -> None:
        gf_timed.ds = simulate(  # type: ignore[attr-defined]
            pile_1d(n, "hk", max_steps=count, t_end=1e3, source=timed))

    counts = {"gf": steps, "pp": steps, "timed": steps}  # the warm-up may lengthen a variant
    best = interleaved({"gf": gf, "pp": pp, "timed": gf_timed}, counts, args.repeats)
    ds_t = gf_timed.ds  # type: ignore[attr-defined]
    t_rate = int(ds_t.attrs["steps"]) * nodes / float(ds_t.attrs["wall_seconds"]) / 1e6
    ds = gf.ds  # type: ignore[attr-defined]
    g_steps = int(ds.attrs["steps"])
    g_rate = g_steps * nodes / float(ds.attrs["wall_seconds"]) / 1e6
    p_rate = counts["pp"] * nodes / best["pp"] / 1e6
    solve_wall, _ = pypde_hk.solve(n, u0, v0, dt, steps, source=src)
    compile_s = solve_wall - best["pp"] * steps / counts["pp"]
    py_steps, py_seconds = python_loop_run(pile_1d(n, "hk", max_steps=steps // 4, t_end=1e3,
                                                   source=str(src)))
    py_rate = py_steps * nodes / py_seconds / 1e6
    return [
        row("hk", "grainflow hk (SSPRK2, whole stepper)", str(n), threads=1, steps=g_steps,
            seconds=float(ds.attrs["wall_seconds"]), mcups=g_rate, vs_pypde=g_rate / p_rate,
            note="target >= 1.3x py-pde: " + ("met" if g_rate >= 1.3 * p_rate else "MISSED")
            + ("" if g_steps == counts["gf"] else f" (static after {g_steps} steps)")),
        row("hk", "py-pde custom numba PDE (SSPRK2, fixed dt)", str(n), threads=1,
            steps=counts["pp"], seconds=best["pp"], mcups=p_rate, vs_pypde=1.0,
            note=f"compiled loop, compilation excluded; one solve() costs {compile_s:.1f} s "
                 f"more (it recompiles on every solve); same scheme: differs from grainflow's "
                 f"tendency by {diff:.1e} after 100 steps"),
        row("hk", "grainflow hk, source f(t) compiled (whole stepper)", str(n), threads=1,
            steps=int(ds_t.attrs["steps"]), seconds=float(ds_t.attrs["wall_seconds"]),
            mcups=t_rate, vs_pypde=t_rate / p_rate,
            note=f"f = {timed!r}, evaluated by the loop before every step"),
        row("hk", "grainflow hk, every step in the Python loop", str(n), threads=1,
            steps=py_steps, seconds=py_seconds, mcups=py_rate, vs_pypde=py_rate / p_rate,
            note="Control(burst=1): what the compiled loop saves; a source that depends on t "
                 "runs so only when its expression cannot be compiled"),
    ]


# --- output ----------------------------------------------------------------------------------

COLUMNS = [("section", "section", 8), ("name", "model / implementation", 44), ("grid", "grid", 8),
           ("threads", "thr", 3), ("steps", "steps", 7), ("seconds", "seconds", 8),
           ("mcups", "M cell-upd/s", 12), ("vs_c", "vs C", 5), ("vs_pypde", "vs py-pde", 9),
           ("mem_mb", "mem MB", 7)]


def fmt(value: Any, key: str) -> str:
    if value is None:
        return "-"
    if key == "seconds":
        return f"{value:.3f}"
    if key in ("mcups", "mem_mb"):
        return f"{value:.1f}" if value < 100 else f"{value:.0f}"
    if key in ("vs_c", "vs_pypde"):
        return f"{value:.2f}"
    return str(value)


def print_table(rows: list[Row]) -> None:
    head = "  ".join(f"{title:<{w}}" for _, title, w in COLUMNS)
    print(head)
    print("-" * len(head))
    for r in rows:
        print("  ".join(f"{fmt(r[key], key):<{w}}" for key, _, w in COLUMNS))
        if r.get("note"):
            print(" " * 10 + "^ " + r["note"])


def _verdict(ok: bool, *involved: Row | None) -> str:
    """``met`` / ``MISSED``, or ``undecided`` when a measurement did not get its cores."""
    if any(r is not None and r.get("contended") for r in involved):
        return "undecided: contended"
    return "met" if ok else "MISSED"


def summary(rows: list[Row], sizes: list[int]) -> list[str]:
    """The issue's targets that these rows decide."""
    lines = []
    two_d = [r for r in rows if r["section"] == "2d" and r["name"].startswith("grainflow")
             and "whole stepper" not in r["name"]]
    by = {(r["name"], r["grid"], r["threads"]): r for r in rows
          if r["section"] == "2d" and r["mcups"]}
    c_name = {1: "C loop", 2: "C loop"}
    for r in two_d:
        if r["vs_c"] is not None:
            c_row = next((c for (name, grid, t), c in by.items() if name.startswith(c_name[1])
                          and grid == r["grid"] and t == r["threads"]), None)
            lines.append(f"2-D {r['name']} {r['grid']} {r['threads']} thr: {r['vs_c']:.2f} of C "
                         f"(target >= 0.60: {_verdict(r['vs_c'] >= 0.6, r, c_row)})")
    names = sorted({r["name"] for r in two_d})
    c_rows = sorted({n for (n, _, _) in by if n.startswith("C loop")})
    for name in [*names, "C loop"]:
        for n in sizes:
            grid = f"{n}^2"
            if name == "C loop":
                one = next((by[k] for k in by if k[0] in c_rows and k[1:] == (grid, 1)), None)
                two = next((by[k] for k in by if k[0] in c_rows and k[1:] == (grid, 2)), None)
            else:
                one, two = by.get((name, grid, 1)), by.get((name, grid, 2))
            if one and two:
                ratio = two["mcups"] / one["mcups"]
                verdict = (" (the yardstick)" if name == "C loop" else
                           f" (target >= 1.7: {_verdict(ratio >= 1.7, one, two)})")
                lines.append(f"2 threads / 1 thread, {name} {grid}: {ratio:.2f}x{verdict}")
        if len(sizes) > 1 and name != "C loop":
            for t in (1, 2):
                a = by.get((name, f"{min(sizes)}^2", t))
                b = by.get((name, f"{max(sizes)}^2", t))
                if a and b:
                    growth = a["mcups"] / b["mcups"]
                    lines.append(f"time per cell-update {max(sizes)}^2 / {min(sizes)}^2, "
                                 f"{name}, {t} thr: {growth:.2f} "
                                 f"(target <= 1.5: {_verdict(growth <= 1.5, a, b)})")
    whole = {(r["name"], r["threads"]): r for r in rows if r["section"] == "whole"}
    for (name, t), r in whole.items():  # the C loops: one build per thread count
        two_c = next((c for (n2, t2), c in whole.items()
                      if t2 == 2 and n2 != name and n2.startswith(name)), None)
        if name.startswith("C loop") and t == 1 and two_c:
            lines.append(f"whole run, 2 threads / 1 thread, {name}: "
                         f"{two_c['mcups'] / r['mcups']:.2f}x (a yardstick)")
    for (name, t), r in whole.items():
        model = name.split(",")[0].split()[-1]
        if r["vs_c"] is not None and model in ("discrete", "discrete-conservative", "hk",
                                               "modified"):
            what = ("its plain numba loop" if model in ("hk", "modified")
                    else "the 16-direction C loop" if "16 directions" in name else "C")
            lines.append(f"whole run, {name} {r['grid']} {t} thr: {r['vs_c']:.2f} of {what} "
                         f"(target >= 0.60: {_verdict(r['vs_c'] >= 0.6, r)})")
        if t == 1 and (name, 2) in whole:
            two = whole[(name, 2)]
            ratio = two["mcups"] / r["mcups"]
            verdict = f"target >= 1.7: {_verdict(ratio >= 1.7, r, two)}"
            ref_one, ref_two = whole.get((r.get("ref"), 1)), whole.get((two.get("ref"), 2))
            if not name.startswith("grainflow"):
                verdict = "a yardstick"
            elif ratio < 1.7 and ref_one and ref_two:
                ref_ratio = ref_two["mcups"] / ref_one["mcups"]
                if ref_ratio < 1.7:  # the machine does not let even the yardstick scale
                    verdict = (f"target >= 1.7: undecided, its yardstick gives only "
                               f"{ref_ratio:.2f}x on this machine")
            lines.append(f"whole run, 2 threads / 1 thread, {name}: {ratio:.2f}x ({verdict})")
    return lines


def readme_table(rows: list[Row], header: str) -> str:
    """The rows with a rate as the README's Markdown table, headed by the machine line."""
    out = [f"Measured {header}", "",
           "| what | grid | threads | M cell-updates/s | of its yardstick | of py-pde |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        if r["mcups"] is None:
            continue
        out.append(f"| {r['name']} | {r['grid']} | {r['threads'] or ''} | "
                   f"{fmt(r['mcups'], 'mcups')} | {fmt(r['vs_c'], 'vs_c')} | "
                   f"{fmt(r['vs_pypde'], 'vs_pypde')} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", default="startup,1d,steps,threads,2d,stencils,whole,hk",
                        help="comma-separated sections (default: all)")
    parser.add_argument("--sizes", default=None, help="2-D sizes N (N x N intervals)")
    parser.add_argument("--threads", default="1,2", help="thread counts, e.g. 1,2")
    parser.add_argument("--repeats", type=int, default=5, help="best of this many")
    parser.add_argument("--cflags", default="-O3", help="flags of the C loop (default -O3)")
    parser.add_argument("--quick", action="store_true", help="small sizes, 2 repeats")
    parser.add_argument("--json", type=Path, help="also write the rows to this JSON file")
    parser.add_argument("--whole-n", type=int, default=None,
                        help="intervals per side of the whole section's 2-D runs (1024)")
    parser.add_argument("--fresh-install", action="store_true",
                        help="time the startup section in a new venv with 'pip install .'")
    parser.add_argument("--readme", action="store_true",
                        help="also print the rows as the README's Markdown table")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--model", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.threads = [int(t) for t in str(args.threads).split(",") if t]
    if args.worker == "2d":
        for r in worker_2d(args.n, args.threads, args.repeats, 1024, args.cflags):
            print(json.dumps(r))
        return 0
    if args.worker == "whole":
        for r in worker_whole(args.n, args.threads, args.repeats, args.cflags):
            print(json.dumps(r))
        return 0
    if args.worker == "memory":
        for r in worker_memory(args.n, args.model):
            print(json.dumps(r))
        return 0
    if args.quick:
        args.repeats = min(args.repeats, 2)
    default_sizes = "64,256" if args.quick else "256,1024,4096"
    args.sizes = [int(s) for s in (args.sizes or default_sizes).split(",") if s]
    sections = {"startup": section_startup, "1d": section_1d, "steps": section_steps,
                "threads": section_threads, "2d": section_2d, "stencils": section_stencils,
                "whole": section_whole, "hk": section_hk}
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in chosen if s not in sections]
    if unknown:
        parser.error(f"unknown section(s) {', '.join(unknown)}; choose from {', '.join(sections)}")
    import numba

    import grainflow

    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    header = (f"grainflow {grainflow.__version__}, numba {numba.__version__}, numpy "
              f"{np.__version__}, Python {platform.python_version()}, {os.cpu_count()} cores "
              f"({cpu_name()}), load "
              f"{os.getloadavg()[0]:.2f}, C compiler {cc or 'none'}; "
              f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(header)
    rows: list[Row] = []
    for name in chosen:
        started = time.perf_counter()
        rows += sections[name](args)
        print(f"[{name} done in {time.perf_counter() - started:.0f} s]", file=sys.stderr)
    print_table(rows)
    lines = summary(rows, args.sizes)
    if lines:
        print("\ntargets:")
        for line in lines:
            print("  " + line)
    print(f"load at the end {os.getloadavg()[0]:.2f}")
    if args.readme:
        print("\n" + readme_table(rows, header))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
