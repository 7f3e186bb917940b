"""Diagnostics: the mass ledger, the properties of Section 5 and summaries of a run.

Everything here reads plain arrays or a finished :class:`xarray.Dataset`; nothing here steps.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from grainflow.kernels.constants import WALL
from grainflow.kernels.frames2d import frame_2d

__all__ = [
    "anisotropy", "frame_diagnostics", "max_slope", "max_slope_2d", "property_report",
    "repose_angle", "stencil_slope", "summary", "summary_lines",
]


def max_slope(u: np.ndarray, dx: float) -> float:
    """Largest ``|one-sided difference of u| / dx`` along every axis."""
    out = 0.0
    for axis in range(u.ndim):
        if u.shape[axis] > 1:
            out = max(out, float(np.abs(np.diff(u, axis=axis)).max()) / dx)
    return out


def max_slope_2d(grid: Any, u: np.ndarray) -> float:
    """Largest axis-direction slope of ``u`` on a 2-D table, (8.4); pairs with a wall are not
    slopes (a wall's ``u`` does not enter the model). In NumPy: the reference of the compiled
    :func:`grainflow.kernels.frames2d.frame_2d` that :func:`frame_diagnostics` uses."""
    walls = grid.wall_mask
    out = 0.0
    for axis in (0, 1):
        d = np.abs(np.diff(u, axis=axis))
        either = walls[1:, :] | walls[:-1, :] if axis == 0 else walls[:, 1:] | walls[:, :-1]
        d[either] = 0.0
        out = max(out, float(d.max()) / grid.dx)
    return out


def frame_diagnostics(grid: Any, u: np.ndarray, v: np.ndarray) -> dict[str, float]:
    """``mass``, ``max_height`` and ``max_slope`` of one frame.

    On a 2-D table also ``footprint``, the area ``dx**2 * #{nodes with u + v > 0}``,
    ``volume``, the integral of ``u + v`` (the same number as ``mass``, named for 2-D), and
    ``steepest_slope``, the largest slope along the 16 directions of the round stencil
    (:func:`stencil_slope`; ``max_slope`` is the axis slope of (8.4)).
    """
    if getattr(grid, "ndim", 1) == 2:
        rows = np.empty((u.shape[0], 4))
        total, top, step, count = frame_2d(np.ascontiguousarray(u), np.ascontiguousarray(v),
                                           np.ascontiguousarray(grid.kinds), rows)
        volume = grid.cell_measure * total
        return {
            "mass": volume,
            "max_height": top,
            "max_slope": step / grid.dx,
            "footprint": grid.cell_measure * count,
            "volume": volume,
            "steepest_slope": stencil_slope(u, grid.dx, grid.kinds),
        }
    h = u + v
    return {
        "mass": grid.integrate(h),
        "max_height": float(h.max()),
        "max_slope": max_slope(u, grid.dx),
    }


def property_report(ds: Any, tol: float = 1e-9) -> dict[str, bool | None]:
    """Check Properties 5.1-5.4 on the saved frames of a result.

    Returns a dictionary ``{"5.1": ok, "5.2": ok, "5.3": ok, "5.4": ok}``; 5.1 applies only
    when no matter was poured in; with a source it is reported ``None`` (not applicable).
    """
    u, v = ds["u"].values, ds["v"].values
    alpha = float(ds.attrs["alpha"])
    scale = max(float((u[0] + v[0]).max()), alpha * float(ds.attrs.get("length", 1.0)))
    h = ds["max_height"].values
    no_source = float(ds["inflow"].values[-1]) == 0.0
    return {
        "5.1": bool((h <= h[0] + tol * scale).all()) if no_source else None,
        "5.2": bool((ds["max_slope"].values <= alpha * (1 + tol)).all()),
        "5.3": bool(u.min() >= -tol * scale and v.min() >= -tol * scale),
        "5.4": bool((np.diff(u, axis=0) >= -tol * scale).all()),
    }


def summary(ds: Any) -> dict[str, Any]:
    """A few numbers that describe a finished run (printed by ``grainflow run``)."""
    mass = ds["mass"].values
    m0 = float(mass[0])
    return {
        "model": ds.attrs["model"],
        "status": ds.attrs.get("status", ""),
        "t": float(ds["time"].values[-1]),
        "steps": int(ds.attrs["steps"]),
        "rejected_steps": int(ds.attrs["rejected_steps"]),
        "static_time": float(ds.attrs.get("static_time", np.nan)),
        "mass_change": float(mass[-1] - m0),
        "ledger_error": float(np.abs(ds["ledger_error"].values).max()),
        "ledger_final": float(ds["ledger_error"].values[-1]),
        "overshoot": float(ds["max_height"].values.max() - ds["max_height"].values[0]),
        "max_slope": float(ds["max_slope"].values.max()),
        "inflow": float(ds["inflow"].values[-1]),
        "outflow": float(ds["outflow"].values[-1]),
        "wall_seconds": float(ds.attrs["wall_seconds"]),
    }


def _bilinear(u: np.ndarray, x0: float, y0: float, dx: float, px: np.ndarray, py: np.ndarray
              ) -> np.ndarray:
    """Bilinear interpolation of nodal ``u`` (nodes at ``x0 + i*dx``, ``y0 + k*dx``)."""
    fi, fk = (px - x0) / dx, (py - y0) / dx
    i = np.clip(np.floor(fi).astype(int), 0, u.shape[1] - 2)
    k = np.clip(np.floor(fk).astype(int), 0, u.shape[0] - 2)
    a, b = fi - i, fk - k
    return ((1 - a) * (1 - b) * u[k, i] + a * (1 - b) * u[k, i + 1]
            + (1 - a) * b * u[k + 1, i] + a * b * u[k + 1, i + 1])


def anisotropy(u: np.ndarray, x: np.ndarray, y: np.ndarray, centre: tuple[float, float],
               angles: int = 32, floor: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """How far a pile is from round: the spread of its drop from the top over directions.

    For radii ``r`` (multiples of ``dx``, from ``2*dx`` out to the pile's foot in its least
    reaching direction) the drop ``u(centre) - u(r, theta)`` is taken along ``angles`` rays
    (bilinear interpolation between nodes) and the ratio of its largest to its smallest value
    over the rays is returned: 1 for a pile of revolution. Radii where the smallest drop is
    below ``floor`` times the height at the centre are left out (near the top, where the
    interpolation error dominates).

    Returns
    -------
    (r, ratio)
        The radii and the largest over smallest drop at each.
    """
    dx = float(x[1] - x[0])
    top = float(_bilinear(u, float(x[0]), float(y[0]), dx, np.array([centre[0]]),
                          np.array([centre[1]]))[0])
    theta = np.linspace(0.0, 2 * np.pi, angles, endpoint=False)
    out_r, out_q = [], []
    r = 2 * dx
    while True:
        px, py = centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta)
        if px.min() < x[0] or px.max() > x[-1] or py.min() < y[0] or py.max() > y[-1]:
            break
        h = _bilinear(u, float(x[0]), float(y[0]), dx, px, py)
        if (h <= 0).any():  # past the foot in some direction
            break
        drop = top - h
        if drop.min() > floor * top:
            out_r.append(r)
            out_q.append(float(drop.max() / drop.min()))
        r += dx
    return np.asarray(out_r), np.asarray(out_q)


def stencil_slope(u: np.ndarray, dx: float, kinds: np.ndarray | None = None) -> float:
    """Largest slope of ``u`` along the 16 directions of the round stencil (axes, diagonals and
    knight's moves, :mod:`grainflow.kernels.stencil`), pairs with a wall left out: the angle of
    repose a pile keeps in more directions than the axes of (8.4)."""
    from grainflow.kernels.stencil import stencil

    st = stencil(16)
    wall = np.zeros(u.shape, bool) if kinds is None else kinds == WALL
    out = 0.0
    ny, nx = u.shape
    for d in range(st.half):
        a, b = int(st.dk[d]), int(st.di[d])
        ks, ki = slice(max(0, -a), min(ny, ny - a)), slice(max(0, -b), min(nx, nx - b))
        here, there = u[ks, ki], u[ks.start + a: ks.stop + a, ki.start + b: ki.stop + b]
        ok = ~(wall[ks, ki] | wall[ks.start + a: ks.stop + a, ki.start + b: ki.stop + b])
        if ok.any():
            out = max(out, float(np.abs(here - there)[ok].max()) / (float(st.h[d]) * dx))
    return out


def repose_angle(ds: Any) -> float:
    """The angle of repose of a result in degrees: its ``repose_angle`` attribute, or
    ``atan(alpha)`` for a result written without one."""
    if "repose_angle" in ds.attrs:
        return float(ds.attrs["repose_angle"])
    return math.degrees(math.atan(float(ds.attrs["alpha"])))


def summary_lines(ds: Any) -> list[str]:
    """The few lines ``grainflow run`` prints at the end of a run: how it ended, the mass
    change and ledger, the overshoot of max(u+v) and the slope, the properties of Section 5."""
    s = summary(ds)
    props = property_report(ds)
    if ds.attrs["static"]:
        state = f"static state reached at t={s['static_time']:.6g} (frames to t={s['t']:.6g})"
    else:
        state = f"{s['status']} at t={s['t']:.6g}"
    created = "created" if s["ledger_final"] >= 0 else "destroyed"
    words = {True: "ok", False: "VIOLATED", None: "n/a (a source pours)"}
    return [
        f"{s['model']}: {state}; "
        f"{s['steps']} steps ({s['rejected_steps']} rejected), {s['wall_seconds']:.2f} s",
        f"  mass change {s['mass_change']:+.6g} (inflow {s['inflow']:.6g}, "
        f"outflow {s['outflow']:.6g})",
        f"  mass ledger: {abs(s['ledger_final']):.3g} {created} by the scheme "
        f"(mass - mass(0) - inflow + outflow = {s['ledger_final']:+.3g} at the end, "
        f"largest |.| {s['ledger_error']:.3g})",
        f"  max(u+v) rose by {s['overshoot']:.6g}; max slope {s['max_slope']:.6g} "
        f"(alpha={ds.attrs['alpha']:g}, angle of repose {repose_angle(ds):.4g} degrees)",
        "  properties: " + ", ".join(f"{k} {words[v]}" for k, v in props.items()),
    ]
