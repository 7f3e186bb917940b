"""What every figure shares: the house style, the Agg backend, atomic saving, the choice of
frames, headings, and the animation formats and writers.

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
    "group_title", "heading", "pick_frames", "save_figure", "style", "styled", "write_frames",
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


def write_frames(fig: Any, update: Any, n_frames: int, tmp: Path, blit: bool, fps: int,
                 dpi: int, suffix: str = ".mp4") -> None:
    """Draw every frame of an animation into ``tmp``: the one writer of every animation.

    ``update(i)`` draws frame ``i`` and returns the artists it changed. With ``blit`` (a GIF
    whose frames differ only in those artists) the frames are blitted and written through
    Pillow with one palette; otherwise each frame is drawn in full and written by matplotlib's
    Pillow writer (``suffix`` ``.gif``) or ffmpeg (``.mp4``).
    """
    from PIL import Image

    if blit:
        canvas = fig.canvas
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        images: list[Any] = []
        for i in range(n_frames):
            canvas.restore_region(background)
            for artist in update(i):
                artist.axes.draw_artist(artist)
            rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB")
            # one palette for the whole run (the colours do not change between frames)
            images.append(rgb.quantize(colors=64) if not images else
                          rgb.quantize(palette=images[0], dither=Image.Dither.NONE))
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(20, round(1000 / fps)), loop=0)
    else:
        import matplotlib.animation as manimation

        writer: Any = (manimation.PillowWriter(fps=fps) if suffix == ".gif"
                       else manimation.FFMpegWriter(fps=fps))
        with writer.saving(fig, tmp, dpi):
            for i in range(n_frames):
                update(i)
                writer.grab_frame()
