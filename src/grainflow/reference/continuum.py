"""NumPy references of the 1-D continuum tendencies: the executable specification the compiled
kernels (:mod:`grainflow.kernels.continuum1d`) are tested against. Imported by tests and
benchmarks only."""

from __future__ import annotations

import numpy as np

from grainflow.models.base import TIE_RTOL, Params

__all__ = ["reference_bcre_tendency", "reference_exchange", "reference_hk_tendency",
           "reference_modified_tendency"]


def reference_exchange(u: np.ndarray, v: np.ndarray, dx: float, p: Params) -> np.ndarray:
    """``gamma*(alpha - |u_x|)*v`` with the upwind ``|u_x|``; zero at the edge nodes."""
    du = np.zeros_like(u)
    slope = np.maximum(np.maximum(u[1:-1] - u[:-2], u[1:-1] - u[2:]), 0.0) / dx
    du[1:-1] = p.gamma * (p.alpha - slope) * v[1:-1]
    return du


def reference_hk_tendency(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """(1.3)-(1.4) semi-discretised in NumPy; returns ``(du, dv, outflow_rate)``."""
    du = reference_exchange(u, v, dx, p)
    g = np.diff(u) / dx  # slope on each interface i+1/2, i = 0..n-1
    v_up = np.where(g > 0, v[1:], v[:-1])
    q = -p.beta * g * v_up
    dv = np.zeros_like(v)
    dv[1:-1] = -(q[1:] - q[:-1]) / dx - du[1:-1] + f[1:-1]
    return du, dv, float(q[-1] - q[0])



def reference_modified_tendency(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """(2.4)-(2.5) semi-discretised in NumPy; returns ``(du, dv, outflow_rate)``.

    Upwind advection from the neighbours higher by more than ``TIE_RTOL*alpha*dx``; a node that
    neither is higher than loses ``beta*(sum of drops)/dx^2*v``.
    """
    du = reference_exchange(u, v, dx, p)
    eps = TIE_RTOL * p.alpha * dx
    rise_l = u[:-2] - u[1:-1]
    rise_r = u[2:] - u[1:-1]
    fed = (rise_l > eps) | (rise_r > eps)
    adv = (np.where(rise_l > eps, rise_l * (v[:-2] - v[1:-1]), 0.0)
           + np.where(rise_r > eps, rise_r * (v[2:] - v[1:-1]), 0.0))
    drain = (np.maximum(-rise_l, 0.0) + np.maximum(-rise_r, 0.0)) * v[1:-1]
    dv = np.zeros_like(v)
    dv[1:-1] = p.beta / dx**2 * np.where(fed, adv, -drain) - du[1:-1] + f[1:-1]
    out = max(u[1] - u[0], 0.0) * v[1] + max(u[-2] - u[-1], 0.0) * v[-2]
    return du, dv, float(p.beta * out / dx)


def reference_bcre_tendency(
    u: np.ndarray, v: np.ndarray, f: np.ndarray, dx: float, p: Params
) -> tuple[np.ndarray, np.ndarray, float]:
    """(1.1)-(1.2) semi-discretised in NumPy; returns ``(du, dv, outflow_rate)``."""
    du = reference_exchange(u, v, dx, p)
    dv = np.zeros_like(v)
    dv[1:-1] = p.s * (v[2:] - v[1:-1]) / dx - du[1:-1] + f[1:-1]
    return du, dv, float(p.s * v[1])
