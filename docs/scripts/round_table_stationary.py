"""Where HK's axis channels on a round table came from: the stationary state solved directly.

HK's stationary state under a constant source ``f`` is fixed by two problems one after the other:
the standing layer solves the discrete eikonal equation ``G(u) = alpha`` on the table (the
exchange vanishes wherever matter rolls), and the rolling layer then solves the stationary
flux form, ``sum of outgoing face fluxes = f*dx**2 + incoming ones``, node by node from the top
down. This script solves both directly (Gauss-Seidel sweeps for the eikonal, one pass in order
of decreasing ``u`` for the flux) for a chosen slope ``G`` and edge, and prints the rolling
layer against ``f*r/(2*alpha*beta)`` on the grid axes and on every node with 0.1 < r < 0.4.

    python docs/scripts/round_table_stationary.py --n 100 --radius 0.48
    python docs/scripts/round_table_stationary.py --n 100 --radius 0.475

Cases: ``first`` is the Rouy-Tourin ``sqrt(gx**2 + gy**2)`` of the one-sided axis drops;
``minmod`` and ``harmonic`` add the limited second-order correction to each axis slope (minmod
or van Leer's harmonic mean of the two second differences); ``sinks`` puts the table's edge at
the first node off the table, ``exact`` at the circle (the slope toward a sink is ``u/theta``
per cell, ``theta`` the fraction of the link inside the circle); ``exact u`` freezes the
standing layer at the exact cone ``alpha*(R - r)``. The slopes here take the axes only (the
octants of grainflow's slope matter at kinks, not on a cone's face).
"""

from __future__ import annotations

import argparse

import numpy as np
from numba import njit

OFF = np.array([[0, 1], [0, -1], [1, 0], [-1, 0]])


@njit(cache=True)
def _limit(a: float, b: float, kind: int) -> float:
    if a * b <= 0.0:
        return 0.0
    if kind == 1:  # minmod
        return a if abs(a) < abs(b) else b
    return 2.0 * a * b / (a + b)  # van Leer's harmonic mean


@njit(cache=True)
def _slope(c: float, u: np.ndarray, act: np.ndarray, theta: np.ndarray, k: int, i: int,
           order: int) -> float:
    g = np.zeros(2)
    floor = 0.0
    for d in range(4):
        dk, di = OFF[d]
        axis = 0 if dk == 0 else 1
        if act[k + dk, i + di]:
            d1 = c - u[k + dk, i + di]
            val = d1
            if order > 0 and act[k + 2 * dk, i + 2 * di] and act[k - dk, i - di]:
                un = u[k + dk, i + di]
                val = d1 + 0.5 * _limit(c - 2 * un + u[k + 2 * dk, i + 2 * di],
                                        u[k - dk, i - di] - 2 * c + un, order)
        else:
            d1 = c / theta[k, i, d]
            val = d1
        floor = max(floor, d1)
        g[axis] = max(g[axis], val)
    return max(np.sqrt(g[0] ** 2 + g[1] ** 2), floor)


@njit(cache=True)
def eikonal(act: np.ndarray, theta: np.ndarray, dx: float, alpha: float, order: int,
            start: np.ndarray) -> np.ndarray:
    """``G(u) = alpha*dx`` on the table, ``u = 0`` off it, by Gauss-Seidel sweeps from
    ``start``."""
    ny, nx = act.shape
    u = start.copy()
    for _ in range(400):
        change = 0.0
        for sweep in range(4):
            for kk in range(1, ny - 1):
                k = kk if sweep % 2 == 0 else ny - 1 - kk
                for ii in range(1, nx - 1):
                    i = ii if sweep < 2 else nx - 1 - ii
                    if not act[k, i]:
                        continue
                    lo, hi = 0.0, u[k, i] + alpha * dx
                    for _ in range(55):
                        mid = 0.5 * (lo + hi)
                        if _slope(mid, u, act, theta, k, i, order) > alpha * dx:
                            hi = mid
                        else:
                            lo = mid
                    change = max(change, abs(u[k, i] - lo))
                    u[k, i] = lo
        if change < 1e-13 * dx:
            break
    return u


def flux_form(u: np.ndarray, act: np.ndarray, theta: np.ndarray, dx: float, beta: float,
              f: float) -> np.ndarray:
    """The stationary rolling layer of HK's upwind flux form on the standing layer ``u``."""
    nx = u.shape[1]
    v, inflow = np.zeros_like(u), np.zeros_like(u)
    for idx in np.argsort(-u, axis=None):
        k, i = divmod(int(idx), nx)
        if not act[k, i]:
            continue
        drops = np.array([u[k, i] / theta[k, i, d] if not act[k + dk, i + di]
                          else max(u[k, i] - u[k + dk, i + di], 0.0)
                          for d, (dk, di) in enumerate(OFF)])
        if drops.sum() <= 0:
            continue
        out = inflow[k, i] + f * dx * dx
        v[k, i] = out / (beta * drops.sum())
        for d, (dk, di) in enumerate(OFF):
            if drops[d] > 0:
                inflow[k + dk, i + di] += out * drops[d] / drops.sum()
    return v


def table(n: int, radius: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    dx = 1.0 / n
    x = np.arange(n + 1) * dx
    xx, yy = np.meshgrid(x, x)
    r = np.hypot(xx - 0.5, yy - 0.5)
    act = r < radius
    act[0, :] = act[-1, :] = act[:, 0] = act[:, -1] = False
    theta = np.ones((*act.shape, 4))
    for k, i in zip(*np.nonzero(act), strict=True):
        for d, (dk, di) in enumerate(OFF):
            if not act[k + dk, i + di]:
                lo, hi = 0.0, 1.0
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    px, py = x[i] + mid * di * dx - 0.5, x[k] + mid * dk * dx - 0.5
                    lo, hi = (mid, hi) if px * px + py * py < radius**2 else (lo, mid)
                theta[k, i, d] = max(lo, 0.05)
    return dx, r, act, theta


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100)
    parser.add_argument("--radius", type=float, default=0.48)
    args = parser.parse_args()
    dx, r, act, theta = table(args.n, args.radius)
    on = act & (r > 0.1) & (r < 0.4)
    c = args.n // 2
    axes = np.zeros_like(on)
    axes[c, :] = axes[:, c] = True
    axes &= on
    v_exact = r / 2.0
    cases = [("exact u", None, "exact")]
    cases += [(slope, order, edge) for slope, order in (("first", 0), ("minmod", 1),
                                                        ("harmonic", 2))
              for edge in ("sinks", "exact")]
    for label, order, edge in cases:
        th = theta if edge == "exact" else np.ones_like(theta)
        if order is None:
            u = np.where(act, args.radius - r, 0.0)
        else:  # from the first-order solution with the same edge
            first = eikonal(act, th, dx, 1.0, 0, np.where(act, 10.0, 0.0)) if order else None
            u = eikonal(act, th, dx, 1.0, order, first if order else np.where(act, 10.0, 0.0))
        v = flux_form(u, act, th, dx, 1.0, 1.0)
        ratio = v / np.where(r > 0, v_exact, 1.0)
        print(f"n={args.n} R={args.radius} slope={label:8s} edge={edge:5s}: axes "
              f"{ratio[axes].min():.3f}-{ratio[axes].max():.3f} (mean {ratio[axes].mean():.3f}), "
              f"nodes {ratio[on].min():.3f}-{ratio[on].max():.3f}, "
              f"mean|u - u*|/dx {np.abs(u - (args.radius - r))[act].mean() / dx:.4f}")


if __name__ == "__main__":
    main()
