"""Diagnostics: the mass ledger, the properties of Section 5 and summaries of a run.

Everything here reads plain arrays or a finished :class:`xarray.Dataset`; nothing here steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from grainflow.kernels.frames2d import frame_2d

__all__ = ["frame_diagnostics", "max_slope", "max_slope_2d", "property_report", "summary"]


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

    On a 2-D table also ``footprint``, the area ``dx**2 * #{nodes with u + v > 0}``, and
    ``volume``, the integral of ``u + v`` (the same number as ``mass``, named for 2-D).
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
