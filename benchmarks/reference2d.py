"""The yardsticks of the 2-D benchmark: the fused C loop (built here) and a plain NumPy version.

Both compute the same representative 2-D step, described at the top of
``c_reference/step2d.c``: deposit (8.1) with one-sided slopes in four directions, splitting
coefficients among the steepest downward directions, the intermediate rolling layer ``v*``,
upwind transport (8.2), and the checks the adaptive stepper makes (Properties 5.1-5.4).
:func:`numpy_step` is the plain vectorised form; :func:`agree` checks that the C loop computes
the same step before it is timed.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Self

import numpy as np

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "c_reference" / "step2d.c"
ENFORCE_ALL = 1 | 2 | 4 | 8
_DOUBLE_P = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")


def compiler() -> str | None:
    """The system C compiler (``cc``, ``gcc`` or ``clang``), or ``None``."""
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def build_library(source: Path, stem: str, openmp: bool, cflags: str,
                  where: Path | None) -> ctypes.CDLL | None:
    """Compile ``source`` into ``where/stem[_omp].so`` and load it; ``None`` if there is no
    compiler or it fails. Without ``where``, a scratch folder, removed once it is loaded."""
    cc = compiler()
    if cc is None:
        return None
    if where is None:
        scratch = Path(tempfile.mkdtemp(prefix="grainflow-bench-"))
        try:
            return build_library(source, stem, openmp, cflags, scratch)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    out = where / (f"{stem}_omp.so" if openmp else f"{stem}.so")
    cmd = [cc, *cflags.split(), "-fPIC", "-shared", str(source), "-o", str(out), "-lm"]
    if openmp:
        cmd.insert(1, "-fopenmp")
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return None
    return ctypes.CDLL(str(out))


#: The arguments of a C step: n, u, v, f, dt, dx, alpha, beta, gamma, max_bound, tol, enforce,
#: u_new, v_new, info, threads, work.
STEP_ARGTYPES: list[Any] = [
    ctypes.c_int, _DOUBLE_P, _DOUBLE_P, _DOUBLE_P,
    ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double, ctypes.c_double,
    ctypes.c_double, ctypes.c_double, ctypes.c_int,
    _DOUBLE_P, _DOUBLE_P, _DOUBLE_P, ctypes.c_int, _DOUBLE_P,
]


@dataclass
class CStep:
    """The C loop loaded with ctypes; ``openmp`` builds with ``-fopenmp``. A subclass names
    another C loop with the same interface (its source, library stem and step function)."""

    lib: ctypes.CDLL
    openmp: bool
    flags: str

    SOURCE: ClassVar[Path] = SOURCE
    STEM: ClassVar[str] = "step2d"
    SYMBOL: ClassVar[str] = "step2d"
    CFLAGS: ClassVar[str] = "-O3"

    @classmethod
    def build(cls, openmp: bool, cflags: str | None = None,
              where: Path | None = None) -> Self | None:
        """Compile the C loop into a shared library; ``None`` if no compiler or it fails."""
        cflags = cls.CFLAGS if cflags is None else cflags
        lib = build_library(cls.SOURCE, cls.STEM, openmp, cflags, where)
        if lib is None:
            return None
        step, size = getattr(lib, cls.SYMBOL), getattr(lib, f"{cls.SYMBOL}_work_per_thread")
        step.restype = ctypes.c_int
        step.argtypes = STEP_ARGTYPES
        size.restype = ctypes.c_size_t
        size.argtypes = [ctypes.c_int]
        return cls(lib, openmp, " ".join([*cflags.split(), *(["-fopenmp"] if openmp else [])]))

    def work(self, n: int, threads: int) -> np.ndarray:
        """The work space for ``threads`` threads on an ``n x n`` mesh (allocated once)."""
        size = getattr(self.lib, f"{self.SYMBOL}_work_per_thread")
        return np.zeros(int(size(n)) * threads)

    def __call__(
        self, u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float,
        alpha: float, beta: float, gamma: float, max_bound: float, tol: float,
        u_new: np.ndarray, v_new: np.ndarray, info: np.ndarray, threads: int, work: np.ndarray,
        enforce: int = ENFORCE_ALL,
    ) -> int:
        """One step and its check into ``u_new, v_new``; the check's code, ``info`` filled."""
        n = u.shape[0] - 1
        step = getattr(self.lib, self.SYMBOL)
        return int(step(n, u, v, f, dt, dx, alpha, beta, gamma, max_bound, tol, enforce, u_new,
                        v_new, info, threads, work))


def numpy_step(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float,
    alpha: float, beta: float, gamma: float, max_bound: float, tol: float,
) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """The same step in plain vectorised NumPy: ``(code, u_new, v_new, info)``."""
    eps = 1e-9 * alpha * dx
    inner = (slice(1, -1), slice(1, -1))
    nbs = ((slice(1, -1), slice(None, -2)), (slice(1, -1), slice(2, None)),
           (slice(None, -2), slice(1, -1)), (slice(2, None), slice(1, -1)))
    c = u[inner]
    drops = [c - u[s] for s in nbs]
    drop = np.maximum(np.maximum(drops[0], drops[1]), np.maximum(drops[2], drops[3]))
    low = np.minimum(np.minimum(u[nbs[0]], u[nbs[1]]), np.minimum(u[nbs[2]], u[nbs[3]]))
    vi = v[inner]
    slope = np.minimum(drop / dx, alpha)
    cap = np.maximum(low + alpha * dx - c, 0.0)
    du = np.where(drop > eps, gamma * dt * (alpha - slope) * vi, np.minimum(vi, cap))
    un = u.copy()
    un[inner] += du
    vs = np.zeros_like(v)
    vs[inner] = vi - du
    # splitting coefficients of the new standing layer, toward directions 0..3
    cn = un[inner]
    d = [cn - un[s] for s in nbs]
    mx = np.maximum(np.maximum(d[0], d[1]), np.maximum(d[2], d[3]))
    tied = [(dk > eps) & (dk >= mx - eps) for dk in d]
    count = sum(t.astype(np.float64) for t in tied)
    w = np.divide(1.0, count, out=np.zeros_like(count), where=count > 0)
    shares = np.zeros((4, *u.shape))
    for k in range(4):
        shares[k][inner] = np.where(tied[k] & (mx > eps), w, 0.0)
    # transport from the higher neighbours (the neighbour's share toward this node)
    toward = (1, 0, 3, 2)
    vsc = vs[inner]
    flux = np.zeros_like(vsc)
    higher = np.zeros(vsc.shape, dtype=bool)
    lower = np.zeros(vsc.shape, dtype=bool)
    for k, s in enumerate(nbs):
        up = un[s] - cn
        hi = up > eps
        flux += np.where(hi, shares[toward[k]][s] * up * (vs[s] - vsc), 0.0)
        higher |= hi
        lower |= up < -eps
    out = np.where(higher, vsc + dt * beta / dx**2 * flux, np.where(lower, 0.0, vsc))
    vn = np.zeros_like(v)
    vn[inner] = out + dt * f[inner]
    outflow = (
        np.sum(shares[0][1:-1, 1] * (un[1:-1, 1] - un[1:-1, 0]) * vs[1:-1, 1])
        + np.sum(shares[1][1:-1, -2] * (un[1:-1, -2] - un[1:-1, -1]) * vs[1:-1, -2])
        + np.sum(shares[2][1, 1:-1] * (un[1, 1:-1] - un[0, 1:-1]) * vs[1, 1:-1])
        + np.sum(shares[3][-2, 1:-1] * (un[-2, 1:-1] - un[-1, 1:-1]) * vs[-2, 1:-1])
    ) * dt * beta
    # the stepper's checks
    vn[(vn < 0.0) & (vn >= -tol)] = 0.0
    bound = alpha * (1.0 + 1e-9) * dx + tol
    slope_bad = np.zeros(u.shape, dtype=bool)
    slope_bad[:, 1:] |= np.abs(np.diff(un, axis=1)) > bound
    slope_bad[1:, :] |= np.abs(np.diff(un, axis=0)) > bound
    codes = np.select(
        [(un < -tol) | (vn < -tol), un < u - tol, un + vn > max_bound + tol, slope_bad],
        [2, 3, 5, 4], 0,
    )
    bad = np.flatnonzero(codes)
    info = np.array([
        float(bad[0]) if bad.size else -1.0, 0.0,
        float(np.abs(un - u).max()), float(np.abs(vn - v).max()),
        float((un + vn).max()), float(vn.max()), float(outflow),
    ])
    return (int(codes.flat[bad[0]]) if bad.size else 0), un, vn, info


def admissible_state(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random state satisfying (8.3)-(8.4): a rough pile below the critical slope, v >= 0.

    Plateaus and exact ties are included on purpose (the flat and cavity lines of (8.1)).
    """
    dx = 1.0 / n
    x = np.linspace(0.0, 1.0, n + 1)
    dist = np.minimum.outer(np.minimum(x, 1 - x), np.minimum(x, 1 - x))
    u = 0.9 * dist * (1.0 + 0.1 * rng.random((n + 1, n + 1)))
    u = np.minimum(u, 0.9 * dist)
    u = np.round(u / (0.05 * dx)) * (0.05 * dx)  # exact ties
    u[u > 0.3] = 0.3  # a plateau
    v = 0.02 * rng.random((n + 1, n + 1)) * (rng.random((n + 1, n + 1)) < 0.7)
    v[0, :] = v[-1, :] = v[:, 0] = v[:, -1] = 0.0
    u[0, :] = u[-1, :] = u[:, 0] = u[:, -1] = 0.0
    return u, v


def agree(step: CStep, threads: int, n: int = 48, seed: int = 6) -> float:
    """Largest difference between the C loop and :func:`numpy_step` on random states."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    failed = 0
    for trial in range(6):
        u, v = admissible_state(n, rng)
        if trial < 4:  # valid steps with a source (Property 5.1 does not hold with one)
            f, dt, bound = 0.5 * rng.random(u.shape), 0.3 / n, 1e300
        else:  # no source, steps far too long: the checks must fail, at the same node
            f, dt, bound = np.zeros_like(u), 200.0 / n, float((u + v).max())
        args = (f, dt, 1.0 / n, 1.0, 1.3, 0.8, bound, 1e-12)
        code, un, vn, info = numpy_step(u, v, *args)
        un_c, vn_c, info_c = np.empty_like(u), np.empty_like(v), np.zeros(7)
        code_c = step(u, v, *args, un_c, vn_c, info_c, threads, step.work(n, threads))
        if code_c != code or (code and info_c[0] != info[0]):
            return float("inf")
        failed += code != 0
        worst = max(worst, float(np.abs(un_c - un).max()), float(np.abs(vn_c - vn).max()),
                    float(np.abs(info_c[2:] - info[2:]).max()))
    return worst if failed == 2 else float("inf")
