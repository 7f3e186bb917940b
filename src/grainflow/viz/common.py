"""What every figure shares: the Agg backend, atomic saving, the choice of frames, headings,
and the animation formats and writers.

Figures are written with the non-interactive Agg backend, atomically (a half-written image or
animation is never left behind).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grainflow.io import atomic_file

__all__ = [
    "agg", "animation_formats", "animation_suffix", "heading", "pick_frames", "save_figure",
    "write_frames",
]


def save_figure(fig: Any, path: str | Path) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_file(path, path.suffix) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight")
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


def heading(ds: Any, title: str, width: int | None = 100) -> str:
    """``title: model (parameters)``, on two lines when longer than ``width`` characters
    (``None``: always one line)."""
    a = ds.attrs
    params = ", ".join(f"{k}={float(a[k]):g}" for k in ("alpha", "beta", "gamma") if k in a)
    model = f"{a.get('model', '')} ({params})" if params else str(a.get("model", ""))
    if not title:
        return model
    one_line = f"{title}: {model}"
    return one_line if width is None or len(one_line) <= width else f"{title}\n{model}"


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
