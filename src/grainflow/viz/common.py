"""What every figure shares: the house style, the Agg backend, atomic saving, the choice of
frames, headings, the animation formats (the writers are in :mod:`grainflow.viz.animation`)
and the local coordinates of a georeferenced result.

Figures are written with the non-interactive Agg backend, atomically (a half-written image or
animation is never left behind), in the house style of ``grainflow.mplstyle`` (a matplotlib
style file shipped in the package, :data:`STYLE`), applied by :func:`styled` for the time a
figure is drawn only (the caller's own matplotlib settings are left as they were).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from grainflow.io import atomic_file
from grainflow.viz.labels import heading

__all__ = [
    "STYLE", "agg", "animation_formats", "animation_suffix", "distinct_frames", "first_busy",
    "group_title", "heading", "local", "pick_frames", "save_figure", "style", "styled",
    "time_text",
]

#: The house style of every figure: a matplotlib style file shipped with grainflow.
STYLE = Path(__file__).with_name("grainflow.mplstyle")

_F = TypeVar("_F", bound=Callable[..., Any])


def style() -> Any:
    """A context in which matplotlib draws in the house style (:data:`STYLE`)."""
    import matplotlib.pyplot as plt

    return plt.style.context(str(STYLE))


def styled(func: _F) -> _F:
    """Draw ``func``'s figure in the house style (:func:`style`), whatever the caller's style."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        agg()
        with style():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_file(path, path.suffix) as tmp:
            fig.savefig(tmp)  # dpi and bounding box from the house style
    finally:
        plt.close(fig)
    return path


def agg() -> Any:
    """matplotlib's pyplot on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pick_frames(times: np.ndarray, count: int) -> list[int]:
    """At most ``count`` frame indices spread evenly over ``times`` (all of them if fewer)."""
    if times.size <= count:
        return list(range(times.size))
    return sorted({round(float(i)) for i in np.linspace(0, times.size - 1, count)})


def first_busy(layers: Sequence[np.ndarray]) -> int:
    """The first frame in which any of ``layers`` (arrays ``(time, ...)``) is not all zero:
    a run that starts from an empty table has nothing to show before it (0 if none is)."""
    busy = np.zeros(layers[0].shape[0], dtype=bool)
    for a in layers:
        busy |= np.abs(a.reshape(a.shape[0], -1)).max(axis=1, initial=0.0) > 0
    hits = np.flatnonzero(busy)
    return int(hits[0]) if hits.size else 0


def distinct_frames(layers: Sequence[np.ndarray], picks: Sequence[int], rtol: float = 1e-3
                    ) -> list[list[int]]:
    """The frames of ``picks`` grouped by likeness: a frame joins the group of the one before
    it when no layer differs from the group's first frame by more than ``rtol`` times the
    largest value of ``layers`` anywhere in the run (1e-3 of the pile's height is less than a
    pixel of a panel a few hundred pixels high).

    Each group is drawn once, as its first frame; the later ones are alike.
    """
    scale = max((float(np.abs(a).max(initial=0.0)) for a in layers), default=0.0) or 1.0
    groups: list[list[int]] = []
    for i in picks:
        if groups:
            j = groups[-1][0]
            if all(float(np.abs(a[i] - a[j]).max(initial=0.0)) <= rtol * scale for a in layers):
                groups[-1].append(i)
                continue
        groups.append([i])
    return groups


def time_text(t: float) -> str:
    """A saved time as a title prints it: ``"0.25"``, ``"1500"`` (not ``"1.5e+03"``)."""
    return f"{t:.4g}" if abs(t) < 1e5 else f"{t:.3e}"


def group_title(times: np.ndarray, group: Sequence[int], unit: str = "") -> str:
    """``"t = 2"``, or ``"t = 2, 3, 4 (alike)"`` for a group of frames that look the same;
    ``unit`` (``"s"``) follows the times."""
    shown = ", ".join(time_text(float(times[i])) for i in group)
    return (f"$t$ = {shown}" + (f" {unit}" if unit else "")
            + (" (alike)" if len(group) > 1 else ""))


def local(ds: Any) -> Any:
    """A 2-D result whose ``x``, ``y`` lie far from 0 (a raster's eastings and northings),
    with both counted from its first node for figures; the offsets are kept in the
    coordinates' ``origin`` attribute, which the axis labels name (``x - 500000 [m]``).
    Other results are returned as they are."""
    if "y" not in getattr(ds, "dims", ()) or ds.sizes.get("x", 0) < 2:
        return ds
    x0, y0 = float(ds["x"][0]), float(ds["y"][0])
    span = max(float(ds["x"][-1]) - x0, float(ds["y"][-1]) - y0)
    if max(abs(x0), abs(y0)) <= 10.0 * span:
        return ds
    out = ds.assign_coords(x=ds["x"] - x0, y=ds["y"] - y0)
    out["x"].attrs = {**ds["x"].attrs, "origin": x0}
    out["y"].attrs = {**ds["y"].attrs, "origin": y0}
    return out


def animation_formats() -> list[str]:
    """The animation formats this machine can write: ``"gif"`` always, ``"mp4"`` with ffmpeg."""
    import matplotlib.animation as manimation

    formats = ["gif"]
    if manimation.writers.is_available("ffmpeg"):
        formats.append("mp4")
    return formats


def animation_suffix(path: Path) -> str:
    """The suffix of an animation file this machine can write (``".gif"``, ``".mp4"``).

    Raises
    ------
    ValueError
        For another suffix, or ``.mp4`` without ffmpeg.
    """
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"{path}: animations are written as .gif or .mp4, not {suffix!r}")
    if suffix == ".mp4" and "mp4" not in animation_formats():
        raise ValueError(f"{path}: writing .mp4 needs ffmpeg, which is not installed")
    return suffix
