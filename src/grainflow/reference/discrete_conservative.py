"""NumPy references of the mass-conserving discrete model: the executable specification its
compiled kernels (:class:`grainflow.models.discrete_conservative.ConservativeDiscrete`) are
tested against. Imported by tests and benchmarks only."""

from __future__ import annotations

import numpy as np

from grainflow.grids import ACTIVE, SINK, WALL
from grainflow.kernels import discrete1d
from grainflow.kernels.stencil import stencil
from grainflow.kernels.stencil_templates import LIMITER_SWEEPS
from grainflow.models.base import TIE_RTOL, Params
from grainflow.reference.discrete import (
    reference_open,
    reference_shares,
    reference_split,
    shifted,
)

__all__ = ["reference_deposit_rate", "reference_step", "reference_step_2d"]


def reference_deposit_rate(
    u: np.ndarray, v: np.ndarray, dt: float, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """(4.1) at a finite rate everywhere (``s = 0`` with no lower side); ``(u_new, v_star)``."""
    eps = TIE_RTOL * p.alpha * dx
    ui, vi = u[1:-1], v[1:-1]
    drop = np.maximum(ui - u[:-2], ui - u[2:])
    slope = np.where(drop > eps, np.minimum(drop / dx, p.alpha), 0.0)
    du = p.gamma * dt * (p.alpha - slope) * vi
    u_new, vs = u.copy(), np.zeros_like(v)
    u_new[1:-1] += du
    vs[1:-1] = vi - du
    return u_new, vs


def reference_step(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dt: float, dx: float, p: Params,
    bound: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One step of :class:`ConservativeDiscrete` in NumPy; returns ``(u_new, v_new, outflow)``."""
    eps = TIE_RTOL * p.alpha * dx
    u_new, vs = reference_deposit_rate(u, v, dt, dx, p)
    r_l, r_r = reference_shares(u_new, eps)
    c = dt * p.beta / dx**2
    drop_l, drop_r = np.zeros_like(u), np.zeros_like(u)
    drop_l[1:-1] = np.minimum(u_new[1:-1] - u_new[:-2], p.alpha * dx)
    drop_r[1:-1] = np.minimum(u_new[1:-1] - u_new[2:], p.alpha * dx)
    q_l = np.where(r_l > 0, c * r_l * drop_l * vs, 0.0)
    q_r = np.where(r_r > 0, c * r_r * drop_r * vs, 0.0)
    n = u.size - 1
    for sweep in range(discrete1d.LIMITER_SWEEPS if bound < np.inf else 0):
        settled = True
        for i in range(1, n) if sweep % 2 == 0 else range(n - 1, 0, -1):
            inflow = q_r[i - 1] + q_l[i + 1]
            after = u_new[i] + vs[i] - q_l[i] - q_r[i] + inflow
            if inflow > 0 and after > bound + 1e-14 * bound:
                theta = max(0.0, (bound - after + inflow) / inflow)
                q_r[i - 1] *= theta
                q_l[i + 1] *= theta
                settled = False
        if settled:
            break
    v_new = np.zeros_like(v)
    v_new[1:-1] = vs[1:-1] - q_l[1:-1] - q_r[1:-1] + q_r[:-2] + q_l[2:] + dt * f[1:-1]
    return u_new, v_new, float((q_l[1] + q_r[-2]) * dx)


def reference_step_2d(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, kinds: np.ndarray, dt: float, dx: float,
    p: Params, bound: float = np.inf,
) -> tuple[np.ndarray, np.ndarray, float]:
    """One 2-D step of :class:`ConservativeDiscrete` in NumPy; returns ``(u_new, v_new, outflow)``.

    ``q[d]`` is what each node sends along direction ``d`` of the stencil of
    ``p.directions``; a node about to rise above ``bound`` has all its inflows scaled by one
    factor, in Jacobi sweeps.
    """
    st = stencil(p.directions)
    dks, dis, hs = st.dk.tolist(), st.di.tolist(), st.h.tolist()
    eps = TIE_RTOL * p.alpha * dx
    act = kinds == ACTIVE
    opn = reference_open(kinds, st.count)

    def reduced_drops(w: np.ndarray) -> np.ndarray:
        return np.stack([np.where(opn[d], (w - shifted(w, dks[d], dis[d])) / hs[d], -np.inf)
                         for d in range(st.count)])

    top = reduced_drops(u).max(axis=0)
    slope = np.where(top > eps, np.minimum(top / dx, p.alpha), 0.0)
    du = np.where(act, p.gamma * dt * (p.alpha - slope) * v, 0.0)
    u_new = u + du
    vs = np.where(act, v - du, 0.0)
    g = reduced_drops(u_new)
    r, a, paired, g1 = reference_split(g, eps, st)
    c = dt * p.beta / dx**2
    cap = p.alpha * dx
    hh = np.asarray(hs)[:, None, None]
    with np.errstate(invalid="ignore"):
        equal = c * r * np.minimum(np.where(r > 0, g, 0.0), cap) * vs / hh
        split = c * vs * a * np.minimum(1.0, cap / np.where(paired, g1, 1.0)) / hh
    q = np.where(r > 0, np.where(paired, split, equal), 0.0)

    def inflows() -> np.ndarray:  # what arrives at each node along each direction
        return np.stack([shifted(q[(d + st.half) % st.count], dks[d], dis[d])
                         for d in range(st.count)]) * opn

    for _ in range(LIMITER_SWEEPS if bound < np.inf else 0):
        ins = inflows()
        inflow = ins.sum(axis=0)
        after = u_new + vs - q.sum(axis=0) + inflow
        bad = act & (inflow > 0) & (after > bound + 1e-14 * bound)
        if not bad.any():
            break
        theta = np.ones_like(inflow)
        theta[bad] = np.maximum(0.0, (bound - after + inflow)[bad] / inflow[bad])
        for d in range(st.count):  # what is sent along d, by the factor of its receiver
            q[d] *= shifted(theta, dks[d], dis[d], 1.0)
    v_new = np.where(act, vs - q.sum(axis=0) + inflows().sum(axis=0) + dt * f, 0.0)
    to_sink = np.stack([shifted(kinds, dks[d], dis[d], WALL) == SINK for d in range(st.count)])
    outflow = float((q * to_sink * opn).sum()) * dx * dx
    return u_new, v_new, outflow
