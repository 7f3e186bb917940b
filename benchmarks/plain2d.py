"""The yardstick of the 2-D continuum models: their scheme as a plain numba loop.

What a numba user would write for grainflow's 2-D ``hk`` and ``modified`` schemes: one
compiled function that runs a number of fixed steps of SSPRK2 (Shu-Osher form,
``y1 = y + dt*L(y)``, ``y' = y/2 + (y1 + dt*L(y1))/2``), each stage one pass over the table
that takes the slope ``G`` (:func:`grainflow.kernels.gradient2d.slope`, the same function the
models use), the exchange, the upwind transport over the four faces and the stage's update of
that node, parallel over rows. It has none of what the stepper adds: no stable step of the
state, no checks of Properties 5.1-5.4, no ledger, no frames, no file. The node arithmetic is
that of :mod:`grainflow.kernels.continuum2d`, operation for operation, so :func:`agree` can
require the same arrays as grainflow's own tendency and stage.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

from grainflow.kernels.constants import ACTIVE, TIE_RTOL, WALL
from grainflow.kernels.gradient2d import edge_drop, slope

_AXES = np.array([0, 2, 4, 6], dtype=np.int64)
_DK = np.array([0, 1, 0, -1], dtype=np.int64)
_DI = np.array([1, 0, -1, 0], dtype=np.int64)


@njit(inline="always")
def _node(hk: bool, u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray,
          edges: np.ndarray, reach: np.ndarray, k: int, i: int, dx: float, alpha: float,
          beta: float, gamma: float, gradient: int) -> tuple[float, float]:
    """``(du, dv)`` of an active node: the arithmetic of ``continuum2d``'s tendencies."""
    vc = v[k, i]
    g = slope(u, kinds, edges, k, i, dx, gradient)
    du = gamma * reach[k, i] * max(alpha - g, 0.0) * vc
    if hk:
        inv = 1.0 / dx
        net = 0.0
        for a in range(4):
            kn, i_n = k + _DK[a], i + _DI[a]
            if kinds[kn, i_n] == WALL:
                continue
            gr = edge_drop(u, kinds, edges, k, i, _AXES[a]) * inv
            net += beta * gr * vc if gr > 0.0 else beta * gr * v[kn, i_n]
        return du, -net * inv - du + f[k, i]
    c = beta / (dx * dx)
    eps = TIE_RTOL * alpha * dx
    acc = 0.0
    fed = False
    drops = 0.0
    for a in range(4):
        kn, i_n = k + _DK[a], i + _DI[a]
        if kinds[kn, i_n] == WALL:
            continue
        d = edge_drop(u, kinds, edges, k, i, _AXES[a])
        if d < -eps:
            fed = True
            acc -= d * (v[kn, i_n] - vc)
        elif d > 0.0:
            drops += d
    if not fed:
        acc = -drops * vc
    return du, c * acc - du + f[k, i]


@njit(parallel=True)
def _stage(hk: bool, a: float, b: float, dt: float, u0: np.ndarray, v0: np.ndarray,
           cu: np.ndarray, cv: np.ndarray, f: np.ndarray, kinds: np.ndarray, edges: np.ndarray,
           reach: np.ndarray, dx: float, alpha: float, beta: float, gamma: float,
           gradient: int, uo: np.ndarray, vo: np.ndarray) -> None:
    """``y_out = a*y0 + b*(y + dt*L(y))`` in one pass (``y0`` read at the node only)."""
    ny, nx = cu.shape
    for k in prange(ny):
        for i in range(nx):
            if kinds[k, i] != ACTIVE:
                du = dv = 0.0
            else:
                du, dv = _node(hk, cu, cv, f, kinds, edges, reach, k, i, dx, alpha, beta,
                               gamma, gradient)
            uo[k, i] = a * u0[k, i] + b * (cu[k, i] + dt * du)
            vo[k, i] = a * v0[k, i] + b * (cv[k, i] + dt * dv)


@njit
def steps(hk: bool, count: int, dt: float, u: np.ndarray, v: np.ndarray, f: np.ndarray,
          kinds: np.ndarray, edges: np.ndarray, reach: np.ndarray, dx: float, alpha: float,
          beta: float, gamma: float, gradient: int, u1: np.ndarray, v1: np.ndarray) -> None:
    """``count`` fixed SSPRK2 steps of ``dt``, in place in ``(u, v)``."""
    for _ in range(count):
        _stage(hk, 0.0, 1.0, dt, u, v, u, v, f, kinds, edges, reach, dx, alpha, beta, gamma,
               gradient, u1, v1)
        _stage(hk, 0.5, 0.5, dt, u, v, u1, v1, f, kinds, edges, reach, dx, alpha, beta,
               gamma, gradient, u, v)


class PlainLoop:
    """The yardstick on a prepared grainflow model's state: ``loop(count)`` runs ``count``
    steps of ``dt`` from a copy of the state (the copy made once)."""

    def __init__(self, model: Any, u: np.ndarray, v: np.ndarray, dt: float) -> None:
        _code, prm, ws = model.loop_family()
        self.kinds, self.edges, self.reach = ws[0], ws[1], ws[2]
        self.dx, self.alpha, self.beta, self.gamma, self.gradient = (
            float(prm[0]), float(prm[1]), float(prm[2]), float(prm[3]), int(prm[4]))
        self.hk = model.name == "hk"
        self.u, self.v = u.copy(), v.copy()
        self.u1, self.v1 = np.empty_like(u), np.empty_like(v)
        self.f = np.zeros_like(u)
        self.dt = dt

    def __call__(self, count: int) -> None:
        steps(self.hk, count, self.dt, self.u, self.v, self.f, self.kinds, self.edges,
              self.reach, self.dx, self.alpha, self.beta, self.gamma, self.gradient, self.u1,
              self.v1)


def agree(scenario: Any, count: int = 3) -> float:
    """Largest difference between ``count`` steps of the yardstick and ``count`` steps of the
    model's own tendency and SSP stages (:mod:`grainflow.kernels.continuum2d`,
    :mod:`grainflow.kernels.stages`) with the same fixed step, from the scenario's state."""
    from grainflow.kernels import stages
    from grainflow.run.simulation import prepare

    model, state, _ = prepare(scenario)
    dt = 0.5 * model.stable_step(state.u, state.v)
    plain = PlainLoop(model, state.u, state.v, dt)
    plain(count)
    u, v = state.u.copy(), state.v.copy()
    f = np.zeros_like(u)
    du, dv = np.empty_like(u), np.empty_like(u)
    stage_u, stage_v = np.empty_like(u), np.empty_like(u)
    for _ in range(count):
        u0, v0 = u.copy(), v.copy()
        cu, cv = u, v
        for a, b in ((0.0, 1.0), (0.5, 0.5)):
            model.tendency(cu, cv, f, du, dv)
            stages.ssp_stage(a, b, dt, u0.ravel(), v0.ravel(), cu.ravel(), cv.ravel(),
                             du.ravel(), dv.ravel(), stage_u.ravel(), stage_v.ravel())
            cu, cv = stage_u.copy(), stage_v.copy()
        u, v = cu, cv
    return float(max(np.abs(u - plain.u).max(), np.abs(v - plain.v).max()))
