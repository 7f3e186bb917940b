"""Instructions per node of the 2-D discrete kernels, counted by valgrind's callgrind.

Wall times on a shared machine move by tens of per cent; instruction counts do not. This script
runs itself under ``valgrind --tool=callgrind`` with instrumentation off, turns it on (through
callgrind's client requests, from a small C library it compiles) only around a few calls of one
kernel at a time, and prints the instructions per node and per node and direction of each.
Parts: ``step`` (the model's step), ``check`` (the stepper's check of it), ``deposit`` and
``shares`` (the first two passes of the paper variant's step). The state is the pile of
``benchmarks/run.py`` (``pile_2d``), one thread. Counts say nothing about stalls: compare them
with the ``stencils`` section of ``run.py``, which times the same kernels.

    python benchmarks/instructions.py                       # 4 and 16 directions, both variants
    python benchmarks/instructions.py --n 96 --calls 3 discrete:16:shares discrete:4:shares
    python benchmarks/instructions.py --sim discrete:4:step discrete:16:step   # and misses
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

DEFAULT = ("discrete:4:step", "discrete:4:check", "discrete:16:step", "discrete:16:check",
           "discrete:16:deposit", "discrete:16:shares", "discrete-conservative:4:step",
           "discrete-conservative:4:check", "discrete-conservative:16:step",
           "discrete-conservative:16:check")

_C = """#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; }
void cg_stop(const char *label) { CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS_AT(label); }
"""


def _part(case: Any, model: Any, d: int, part: str) -> Any:
    """A function of no arguments that makes one call of ``part``."""
    from grainflow.kernels import discrete2d
    from grainflow.kernels.constants import TIE_RTOL

    p, dx = model.params, case.grid.dx
    eps = TIE_RTOL * p.alpha * dx

    def step() -> None:
        model.step(case.u, case.v, case.f, case.dt, case.un, case.vn)

    if part == "step":
        return step
    step()  # the other parts work on the step's result
    if part == "check":
        return lambda: case.check(case.u, case.v, case.un, case.vn, dx, case.alpha,
                                  case.max_bound, case.tol, case.enforce, case.info)
    if part == "deposit" and d == 4:
        return lambda: discrete2d.deposit(case.u, case.v, model._kinds, case.dt, dx, p.alpha,
                                          p.gamma, eps, case.un, model._vs, model._span,
                                          model._walls)
    if part == "deposit":
        return lambda: model.kernels.deposit(case.u, case.v, model._kinds,
                                             model.open_directions, case.dt, dx, p.alpha,
                                             p.gamma, eps, case.un, model._vs,
                                             model._scratch[8], False)
    if part == "shares" and d == 4:
        return lambda: discrete2d.share_masks(case.un, model._kinds, eps, model._mask,
                                              model._walls)
    if part == "shares":
        return lambda: model.kernels.shares(case.un, model._kinds, model.open_directions, eps,
                                            *model._scratch[4:6])
    raise SystemExit(f"unknown part {part!r} (step, check, deposit, shares)")


def inside(lib: str, n: int, calls: int, configs: list[str]) -> None:
    """Under valgrind: count each configuration's calls between two client requests."""
    sys.path.insert(0, str(Path(__file__).parent))
    from run import KernelCase, pile_2d

    from grainflow import threads as gthreads

    cg = ctypes.CDLL(lib)
    for cfg in configs:
        model_name, d, part = cfg.split(":")
        case = KernelCase(pile_2d(n, model_name, directions=int(d)))
        fn = _part(case, case.model, int(d), part)
        with gthreads.using(1):
            fn()  # compiled or loaded, outside the count
            cg.cg_start()
            for _ in range(calls):
                fn()
            cg.cg_stop(f"{cfg}:{n}:{calls}".encode())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("configs", nargs="*", help="MODEL:DIRECTIONS:PART (default: a set)")
    ap.add_argument("--n", type=int, default=96, help="intervals a side (96)")
    ap.add_argument("--calls", type=int, default=3, help="calls counted per part (3)")
    ap.add_argument("--sim", action="store_true",
                    help="also simulate branches and caches: mispredictions, L1 read misses")
    ap.add_argument("--inside", help=argparse.SUPPRESS)
    args = ap.parse_args()
    configs = args.configs or list(DEFAULT)
    if args.inside:
        inside(args.inside, args.n, args.calls, configs)
        return 0
    if not shutil.which("valgrind"):
        print("valgrind is not installed", file=sys.stderr)
        return 1
    work = Path(tempfile.mkdtemp(prefix="grainflow-callgrind-"))
    try:
        (work / "cg.c").write_text(_C)
        lib = work / "libcg.so"
        subprocess.run(["cc", "-O2", "-shared", "-fPIC", str(work / "cg.c"), "-o", str(lib)],
                       check=True)
        env = dict(os.environ, NUMBA_NUM_THREADS="1")
        sim = ["--branch-sim=yes", "--cache-sim=yes"] if args.sim else []
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", *sim,
                        f"--callgrind-out-file={work / 'out'}", sys.executable, __file__,
                        "--inside", str(lib), "--n", str(args.n), "--calls", str(args.calls),
                        *configs], check=True, env=env, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        print(f"callgrind, {args.n}^2 intervals, {args.calls} calls each, one thread")
        print(f"{'model':22s} {'dirs':>4s} {'part':8s} {'Ir/node':>9s} {'Ir/node/dir':>12s}"
              + ("   mispredicted branches, L1 read misses per node" if args.sim else ""))
        for dump in sorted(work.glob("out*"), key=lambda p: p.stat().st_mtime):
            text = dump.read_text()
            label = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
            events = re.search(r"^events: (.*)$", text, re.M)
            total = re.search(r"^totals: (.*)$", text, re.M)
            if not (label and events and total):
                continue
            model_name, d, part, n, calls = label.group(1).split(":")
            nodes = int(calls) * (int(n) + 1) ** 2
            per = {e: int(c) / nodes for e, c in zip(events.group(1).split(),
                                                     total.group(1).split(), strict=True)}
            extra = (f"   {per['Bcm']:.2f}, {per['D1mr']:.2f}" if "Bcm" in per else "")
            print(f"{model_name:22s} {d:>4s} {part:8s} {per['Ir']:9.1f} "
                  f"{per['Ir'] / int(d):12.2f}{extra}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
